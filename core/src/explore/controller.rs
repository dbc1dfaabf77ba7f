//! The KL-E3 controller (docs/design.md "One control cycle", the paper's Algorithm 1): plan an
//! exploratory window (τ, λ, δμ⋆) from the coverage objective, commit to it, and otherwise apply
//! the equilibrium policy μ.

use crate::cost::TaskCost;
use crate::explore::adjoint::Adjoint;
use crate::explore::coverage::{ColumnHelper, Coverage, ImportanceError};
use crate::explore::domain::SearchDomain;
use crate::explore::mu_star::{clamp_with_cap, solve_qp, MuStarProblem, QpStatus};
use crate::explore::rollout::{
    ClosedLoop, LimitBox, LinearStep, Problem, StepScratch, Traj, TrialOutcome, TrialWindow,
};
use crate::explore::settings::{Kle3Settings, QpMethod, SettingsError, TauRule, WindowControl};
use crate::explore::trial_worker::{ColumnWorker, TrialSetup, TrialWorker};
use crate::integrate::IntegratorWorkspace;
use crate::linalg::{check_pd, check_shape, Matrix, Vector};
use crate::plant::{check_len, Plant};
use crate::policy::EquilibriumPolicy;
use std::sync::Arc;

mod plan;

use super::cycle::*;

/// The KL-E3 controller: coverage objective, adjoint, μ⋆, τ/λ switching, committed windows.
///
/// Typical use in your own loop, once per control period `dt` (here a planar double integrator
/// held at the origin by LQR, exploring where the importance is high):
/// ```
/// use kle3_core::explore::{Kle3Controller, Kle3Settings, SearchDomain};
/// use kle3_core::linalg::diag;
/// use kle3_core::{Bounds, Dims, LinearPlant, LqrPolicy, Matrix, Plant, QuadraticCost, Vector};
///
/// let (mut a, b) = (Matrix::zeros(4, 4), Matrix::from_row_slice(4, 2, &[0., 0., 0., 0., 1., 0., 0., 1.]));
/// a[(0, 2)] = 1.0;
/// a[(1, 3)] = 1.0;
/// let plant = LinearPlant::new(a, b)?
///     .with_dims(Dims::named(["px", "py", "vx", "vy"], ["ax", "ay"]))?
///     .with_bounds(Bounds::symmetric(2, 4.0)?)?;
/// let policy = LqrPolicy::about(&plant, &Vector::zeros(4), &Vector::zeros(2), &Matrix::identity(4, 4), &Matrix::identity(2, 2))?;
/// let cost = QuadraticCost::new(Matrix::identity(4, 4) * 0.1, Matrix::zeros(2, 2), Matrix::zeros(4, 4), Vector::zeros(4), Vector::zeros(2))?;
/// let domain = SearchDomain::new(plant.dims(), &[("px", -1.0, 1.0), ("py", -1.0, 1.0)])?;
/// let settings = Kle3Settings { dt: 0.02, horizon: 0.5, kl_weight: 20.0, ..Default::default() };
/// let mut ctl = Kle3Controller::new(Box::new(plant.clone()), Box::new(policy), Box::new(cost), domain,
///     &diag(&[0.02, 0.02]), &diag(&[0.05, 0.05]), settings)?;
///
/// // Importance p̃(s) ≥ 0 of search-domain samples: here a bump at (0.5, 0.5).
/// let mut importance = |s: &[Vector], out: &mut [f64]| {
///     for (o, si) in out.iter_mut().zip(s) {
///         *o = (-((si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2)) / 0.05).exp();
///     }
/// };
/// let (mut x, mut u, mut next) = (Vector::zeros(4), Vector::zeros(2), Vector::zeros(4));
/// let mut explored = 0;
/// for i in 0..200 {
///     let d = ctl.step(i as f64 * 0.02, &x, &mut importance, &mut u)?; // plan + control + remember
///     explored += usize::from(d.lambda > 0.0 && d.planned);
///     plant.step(&x, &u, 0.02, &mut next); // your robot (here: the model itself)
///     std::mem::swap(&mut x, &mut next);
/// }
/// assert!(explored > 0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Kle3Controller {
    /// Shared with the line-search workers while a line search runs (see [`Self::problem_mut`]).
    p: Arc<Problem>,
    settings: Kle3Settings,
    coverage: Coverage,
    nom: Traj,
    trial: Traj,
    adj: Adjoint,
    r: Matrix,
    r_inv: Matrix,
    r_diag: Option<Vector>,
    p_tilde: Vec<f64>,
    mig: Vec<f64>,
    delta_k: Vec<Vector>,
    lo: Vector,
    hi: Vector,
    vx: Vector,
    hx: Matrix,
    cap_c: Vector,
    delta: Vector,
    v_point: Vector,
    cycle: usize,
    /// The committed window (preallocated; meaningful while `window_active`).
    win: Window,
    window_active: bool,
    /// When a stop rule ended exploration \[s\] (never restarted).
    stopped_at: Option<f64>,
    /// Trial windows refused by the state limits.
    limit_refusals: usize,
    guard: Guard,
    diag: CycleDiagnostics,
    /// Where the last planning cycle's time went.
    stage_times: StageTimes,
    /// Breakpoints of the capped clamp (2·nu).
    qp_scratch: Vec<f64>,
    /// A line-search trial keeps the previous trial's shared steps (off only in the test that
    /// checks it changes nothing).
    pub(crate) reuse_trials: bool,
    /// Threads that run line-search trials next to the calling one (threads − 1 of them).
    workers: Vec<TrialWorker>,
    /// A trial posted to a worker is waited for, never taken back (only in tests, so that the
    /// workers' path is exercised whatever their wake-up time).
    pub(crate) patient_workers: bool,
    /// The line search's distinct window lengths (iteration, steps), preallocated.
    ls_candidates: Vec<(usize, usize)>,
}

// The controller may be moved to another thread (its workers and the shared problem included).
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Kle3Controller>();
};

/// The window guard's state (preallocated).
struct Guard {
    /// Whether `excess` belongs to the window starting at `tau`.
    in_window: bool,
    tau: f64,
    /// Σ [V(xₖ₊₁) − V(Φ(xₖ, μ(xₖ)))] over the window's steps so far.
    excess: f64,
    /// Φ(x, μ(x)) of the last step, and Φ(x, u).
    pred_mu: Vector,
    pred_u: Vector,
    mu: Vector,
    step: StepScratch,
    /// Integrator scratch for a control period when it differs from the planning step.
    ws: IntegratorWorkspace,
    /// Windows ended early so far.
    cuts: usize,
}

impl Kle3Controller {
    /// Builds a controller for the planning `model`, equilibrium `policy` and task `cost`, a
    /// search `domain`, coverage covariance `sigma` (d×d SPD) and μ⋆ weight `r` (nu×nu SPD).
    pub fn new(
        model: Box<dyn Plant>,
        policy: Box<dyn EquilibriumPolicy>,
        cost: Box<dyn TaskCost>,
        domain: SearchDomain,
        sigma: &Matrix,
        r: &Matrix,
        settings: Kle3Settings,
    ) -> Result<Self, ControllerError> {
        settings.validate()?;
        let dims = model.dims().clone();
        let (nx, nu) = (dims.nx, dims.nu);
        if policy.nx() != nx || policy.nu() != nu {
            return Err(ControllerError::Dimension(format!(
                "policy is for nx = {}, nu = {} but the model has nx = {nx}, nu = {nu}",
                policy.nx(),
                policy.nu()
            )));
        }
        for c in domain.components() {
            let ok = match *c {
                crate::explore::domain::Component::State(i) => i < nx,
                crate::explore::domain::Component::Control(i) => i < nu,
            };
            if !ok {
                return Err(ControllerError::Dimension(format!(
                    "search domain component {c:?} does not exist in the model (nx = {nx}, nu = {nu})"
                )));
            }
        }
        check_shape("R (exploration weight)", r, nu, nu)?;
        check_pd("R (exploration weight)", r)?;
        let bounds = model.control_bounds().clone();
        if bounds.len() != nu {
            return Err(ControllerError::Dimension(format!(
                "model control bounds have length {} but nu = {nu}",
                bounds.len()
            )));
        }
        let r_inv = r.clone().cholesky().expect("checked SPD").inverse();
        let is_diag = (0..nu).all(|i| (0..nu).all(|j| i == j || r[(i, j)] == 0.0));
        let r_diag = is_diag.then(|| r.diagonal());
        let h = settings.horizon_steps();
        let constant_jacobians = model.has_constant_jacobians().then(|| {
            let (mut a, mut b) = (Matrix::zeros(nx, nx), Matrix::zeros(nx, nu));
            model.jacobians(&Vector::zeros(nx), &Vector::zeros(nu), &mut a, &mut b);
            (a, b)
        });
        // The model's own substeps unless the settings say otherwise (a plant may say 0: one).
        let substeps = settings.substeps.unwrap_or_else(|| model.substeps()).max(1);
        if substeps > 1000 {
            return Err(SettingsError {
                field: "substeps",
                value: format!("{substeps} (the planning model's Plant::substeps)"),
                expected: "at most 1000 integrator steps per planning step: set `substeps`".into(),
            }
            .into());
        }
        let linear_step = constant_jacobians.is_some().then(|| {
            LinearStep::new(
                model.as_ref(),
                settings.integrator,
                settings.planning_dt(),
                substeps,
            )
        });
        let closed_loop = match (&linear_step, policy.affine(), settings.closed_loop) {
            (Some(ls), Some(a), true) => ClosedLoop::new(ls, a, h),
            _ => None,
        };
        let d = domain.dim();
        let mut coverage = Coverage::new(
            &domain,
            sigma,
            settings.samples,
            settings.memory_points(),
            h,
            settings.seed,
            settings.p_floor,
        )?;
        if settings.planning_dt() != settings.dt {
            // Remembered every dt, predicted every plan_dt: q stays a time average.
            coverage.set_memory_weight(settings.dt / settings.planning_dt());
        }
        let p = Problem {
            model,
            policy,
            cost,
            domain,
            bounds,
            integrator: settings.integrator,
            substeps,
            dt: settings.planning_dt(),
            h,
            nx,
            nu,
            barrier_weight: settings.barrier_weight,
            state_limits: Vec::new(),
            limit_box: LimitBox::new(nx, &[]),
            linear_step,
            constant_jacobians,
            fused_linear: true,
            closed_loop,
        };
        let nom = Traj::new(&p, d);
        let trial = Traj::new(&p, d);
        let adj = Adjoint::new(&p, d);
        // No more threads than this process may run on at once.
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let workers = TrialWorker::spawn_n(settings.threads.min(cores) - 1, &p, &coverage, d);
        Ok(Self {
            nom,
            trial,
            adj,
            r: r.clone(),
            r_inv,
            r_diag,
            p_tilde: vec![0.0; settings.samples],
            mig: vec![0.0; h],
            delta_k: vec![Vector::zeros(nu); h],
            lo: Vector::zeros(nu),
            hi: Vector::zeros(nu),
            vx: Vector::zeros(nx),
            hx: Matrix::zeros(nx, nu),
            cap_c: Vector::zeros(nu),
            delta: Vector::zeros(nu),
            v_point: Vector::zeros(d),
            cycle: 0,
            win: Window {
                tau: 0.0,
                lambda: 0.0,
                delta: Vector::zeros(nu),
                u_star: Vector::zeros(nu),
                beta: 0.0,
            },
            window_active: false,
            stopped_at: None,
            limit_refusals: 0,
            guard: Guard {
                in_window: false,
                tau: f64::NAN,
                excess: 0.0,
                pred_mu: Vector::zeros(nx),
                pred_u: Vector::zeros(nx),
                mu: Vector::zeros(nu),
                step: StepScratch::new(&p),
                ws: IntegratorWorkspace::new(nx),
                cuts: 0,
            },
            diag: CycleDiagnostics::default(),
            stage_times: StageTimes::default(),
            qp_scratch: Vec::with_capacity(2 * nu),
            reuse_trials: true,
            workers,
            patient_workers: false,
            ls_candidates: Vec::with_capacity(settings.k_max),
            coverage,
            settings,
            p: Arc::new(p),
        })
    }

    /// Where the last planning cycle's time went, per stage (all zero if it did not plan).
    pub fn stage_times(&self) -> &StageTimes {
        &self.stage_times
    }

    /// For a linear planning model: one planning step as x⁺ = Φ_x x + Φ_u u + φ₀ (Φ_x nx×nx,
    /// Φ_u nx×nu, φ₀ length nx; exactly the integrator's step) and the model's constant
    /// control matrix h = f_u (nx×nu). `None` for a nonlinear model.
    pub fn linear_planning_step(&self) -> Option<(Matrix, Matrix, Vector, Matrix)> {
        let ls = self.p.linear_step.as_ref()?;
        let (nx, nu) = (self.p.nx, self.p.nu);
        let (_, fu) = self.p.constant_jacobians.as_ref()?;
        Some((
            Matrix::from_column_slice(nx, nx, ls.phi_x()),
            Matrix::from_column_slice(nx, nu, ls.phi_u()),
            ls.phi_0.clone(),
            fu.clone(),
        ))
    }

    /// The state limits a trial window's predicted path must stay in: (state index, lower,
    /// upper) ([`Self::set_state_limits`]).
    pub fn state_limits(&self) -> &[(usize, f64, f64)] {
        &self.p.state_limits
    }

    /// The task cost J's running and terminal terms are taken from.
    pub fn cost(&self) -> &dyn TaskCost {
        self.p.cost.as_ref()
    }

    /// The last plan's nominal rollout under μ: x_0..x_H at the planning step (H + 1 states).
    pub fn nominal_states(&self) -> &[Vector] {
        &self.nom.xs
    }

    /// R of μ⋆ (nu×nu SPD).
    pub fn r(&self) -> &Matrix {
        &self.r
    }

    /// The settings.
    pub fn settings(&self) -> &Kle3Settings {
        &self.settings
    }
    /// The search domain.
    pub fn domain(&self) -> &SearchDomain {
        &self.p.domain
    }
    /// Integrator steps per planning step as planned: `settings().substeps`, or the model's
    /// own [`Plant::substeps`] (≥ 1).
    pub fn substeps(&self) -> usize {
        self.p.substeps
    }
    /// Whether the free steps and the adjoint run on the closed loop's powers
    /// ([`Kle3Settings::closed_loop`] set, and a linear model under an affine μ whose table fits).
    pub fn uses_closed_loop(&self) -> bool {
        self.p.closed_loop.is_some()
    }
    /// The planning model.
    pub fn model(&self) -> &dyn Plant {
        self.p.model.as_ref()
    }
    /// The equilibrium policy.
    pub fn policy(&self) -> &dyn EquilibriumPolicy {
        self.p.policy.as_ref()
    }
    /// The coverage state (samples, p, memory).
    pub fn coverage(&self) -> &Coverage {
        &self.coverage
    }
    /// The committed window, if any.
    pub fn window(&self) -> Option<&Window> {
        self.window_active.then_some(&self.win)
    }
    /// Diagnostics of the last cycle.
    pub fn diagnostics(&self) -> &CycleDiagnostics {
        &self.diag
    }
    /// MIG(t_k) over the horizon from the last planning cycle (length H).
    pub fn mig_profile(&self) -> &[f64] {
        &self.mig
    }
    /// δμ⋆(t_k) = μ⋆(t_k) − μ(x_k) over the horizon from the last planning cycle (length H; the
    /// exact clamp, or the saturated unconstrained proxy on the QP path — at τ the QP solution).
    pub fn deviations(&self) -> &[Vector] {
        &self.delta_k
    }
    /// Planning steps H.
    pub fn horizon_steps(&self) -> usize {
        self.p.h
    }
    /// The KL weight of the next planning cycle, w₀·γ^(i+1).
    pub fn kl_weight(&self) -> f64 {
        self.settings.kl_weight * self.settings.kl_decay.powi(self.cycle as i32 + 1)
    }

    fn check_state(&self, x: &Vector) -> Result<(), ControlError> {
        check_len("x", x, self.p.nx)?;
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ControlError::NonFiniteState { index, value });
        }
        Ok(())
    }

    /// Starts a planning cycle: draws samples (unless fixed), evaluates `importance` on them and
    /// sets p, precomputes the memory part of q. Called by [`Self::plan`]; public so that the
    /// objective can be evaluated on the same cycle data ([`Self::objective`]).
    pub fn begin_cycle(
        &mut self,
        importance: &mut dyn FnMut(&[Vector], &mut [f64]),
    ) -> Result<(), ImportanceError> {
        if !self.settings.fixed_samples && self.cycle > 0 {
            self.coverage.resample(&self.p.domain);
        }
        importance(self.coverage.samples(), &mut self.p_tilde);
        self.coverage.set_importance(&self.p_tilde)?;
        self.coverage.prepare();
        Ok(())
    }

    /// J of the nominal rollout from x0 with the current cycle data (no window).
    pub fn objective(&mut self, x0: &Vector) -> f64 {
        let w = self.kl_weight();
        self.nom
            .simulate(&self.p, &mut self.coverage, w, x0, None, None)
    }

    /// J of a rollout from x0 with a window of `steps` steps starting at step `start` applying
    /// δ = `delta` (clamped to the horizon). Re-evaluates the nominal rollout from x0 first.
    pub fn objective_with_window(
        &mut self,
        x0: &Vector,
        start: usize,
        steps: usize,
        delta: &Vector,
    ) -> f64 {
        self.objective(x0);
        let w = self.kl_weight();
        let start = start.min(self.p.h - 1);
        let steps = steps.min(self.p.h - start);
        let window = TrialWindow {
            start,
            steps,
            delta,
            hold: self.settings.window_control == WindowControl::Hold,
            beta_cap: None,
            reuse: false,
        };
        self.trial.simulate(
            &self.p,
            &mut self.coverage,
            w,
            x0,
            Some(window),
            Some(&self.nom),
        )
    }

    /// J from x0 and its exact gradient ∂J/∂x0 = ρ_0 (written into `grad`, length nx).
    pub fn objective_gradient(&mut self, x0: &Vector, grad: &mut Vector) -> f64 {
        let j = self.objective(x0);
        let w = self.kl_weight();
        // The workers spin only while a cycle plans: this runs on the calling thread alone.
        self.adj
            .run(&self.p, &mut self.coverage, w, &self.nom, &[], false);
        grad.copy_from(&self.adj.rho[0]);
        j
    }

    /// The adjoint ρ_k (k = 0..H) of the last [`Self::objective_gradient`] or plan.
    pub fn costate(&self) -> &[Vector] {
        &self.adj.rho
    }

    /// Plans at time `t` from the measured state `x` unless a committed window is pending, and
    /// returns the diagnostics. Does not apply anything: see [`Self::control`].
    pub fn plan(
        &mut self,
        t: f64,
        x: &Vector,
        importance: &mut dyn FnMut(&[Vector], &mut [f64]),
    ) -> Result<&CycleDiagnostics, ControlError> {
        self.check_state(x)?;
        // Zero unless this cycle plans.
        self.stage_times = StageTimes::default();
        // Window and stop times are compared at half a control period.
        let dt = self.settings.dt;
        self.diag.t = t;
        self.diag.v = self.p.policy.lyapunov().map_or(f64::NAN, |v| v.value(x));
        if self.window_active {
            if t < self.win.tau + self.win.lambda - 0.5 * dt {
                self.diag.planned = false;
                self.diag.mode = self.mode_at(t);
                self.diag.fallback = None;
                return Ok(&self.diag);
            }
            self.window_active = false;
        }
        if self.stopped_at.is_none() && self.settings.stop_after.is_some_and(|s| t >= s - 0.5 * dt)
        {
            self.stopped_at = Some(t);
        }
        if self.stopped_at.is_some() {
            self.reset_diag(0.0);
            self.diag.fallback = Some(Fallback::Stopped);
            self.diag.mode = self.mode_at(t);
            return Ok(&self.diag);
        }
        self.plan_now(t, x, importance);
        self.cycle += 1;
        self.diag.mode = self.mode_at(t);
        Ok(&self.diag)
    }

    fn reset_diag(&mut self, kl_weight: f64) {
        let d = &mut self.diag;
        d.planned = true;
        d.kl_weight = kl_weight;
        d.j0 = f64::NAN;
        d.j_lambda = f64::NAN;
        d.kl = f64::NAN;
        d.mig_tau = 0.0;
        d.tau = f64::NAN;
        d.lambda = 0.0;
        d.delta_norm = 0.0;
        d.beta = 0.0;
        d.bound = 0.0;
        d.line_search_iterations = 0;
        d.qp_status = QpStatus::NotRun;
        d.fallback = None;
    }

    fn mode_at(&self, t: f64) -> Mode {
        let dt = self.settings.dt;
        match self.window() {
            Some(w) if t >= w.tau - 0.5 * dt && t < w.tau + w.lambda - 0.5 * dt => Mode::Exploring,
            Some(w) if t < w.tau - 0.5 * dt => Mode::Scheduled,
            _ => Mode::Equilibrium,
        }
    }

    /// The control to apply at time `t` in state `x` (length nx) under the current schedule,
    /// written into `u` (length nu), saturated. Returns the mode.
    pub fn control(&self, t: f64, x: &Vector, u: &mut Vector) -> Mode {
        let mode = self.mode_at(t);
        match (self.window(), mode) {
            (Some(w), Mode::Exploring) => match self.settings.window_control {
                WindowControl::Hold => u.copy_from(&w.u_star),
                WindowControl::Feedback => {
                    self.p.policy.control(x, u);
                    *u += &w.delta;
                    self.p.bounds.clamp(u);
                }
            },
            _ => self.p.policy.control(x, u),
        }
        mode
    }

    /// Remembers the visited point Π[x; u] for the time-averaged statistics.
    pub fn remember(&mut self, x: &Vector, u: &Vector) {
        self.p.domain.project(x, u, &mut self.v_point);
        self.coverage.remember(&self.v_point);
    }

    /// One whole cycle: [`Self::plan`], [`Self::control`] into `u`, [`Self::remember`] (x, u).
    pub fn step(
        &mut self,
        t: f64,
        x: &Vector,
        importance: &mut dyn FnMut(&[Vector], &mut [f64]),
        u: &mut Vector,
    ) -> Result<&CycleDiagnostics, ControlError> {
        check_len("u", u, self.p.nu)?;
        self.plan(t, x, importance)?;
        let mut mode = self.control(t, x, u);
        self.diag.window_cut = false;
        if mode == Mode::Exploring && self.settings.window_guard {
            mode = self.guard(x, u);
        } else {
            self.guard.in_window = false;
        }
        self.diag.mode = mode;
        self.remember(x, u);
        Ok(&self.diag)
    }

    /// Limits the exploration windows may not cross: (state index, lower, upper) boxes. A trial
    /// window whose predicted path (on the planning model, over the horizon) leaves one is
    /// refused, and none is planned while the measured state is outside. Refuses an index
    /// ≥ nx or bounds that are not lower < upper.
    pub fn set_state_limits(&mut self, limits: &[(usize, f64, f64)]) -> Result<(), String> {
        for &(i, lo, hi) in limits {
            if i >= self.p.nx {
                return Err(format!(
                    "state limit on component {i}: the model has {} states",
                    self.p.nx
                ));
            }
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(format!(
                    "state limit on component {i}: [{lo}, {hi}] is not lower < upper"
                ));
            }
        }
        self.problem_mut().set_limits(limits);
        Ok(())
    }

    /// The problem, to change between plans: only a line search shares it with the workers, and
    /// each releases it before returning.
    pub(crate) fn problem_mut(&mut self) -> &mut Problem {
        // A line search cut short by a panic may have left a worker holding it.
        for w in &self.workers {
            w.end_wait();
        }
        Arc::get_mut(&mut self.p).expect("no line-search worker holds the problem between plans")
    }

    /// Line-search threads in use: [`Kle3Settings::threads`], at most the cores this process may
    /// run on (`std::thread::available_parallelism`, which follows a CPU affinity mask), less
    /// any worker whose thread could not be started.
    pub fn threads(&self) -> usize {
        1 + self.workers.len()
    }

    /// Replaces the line-search workers by `threads − 1` new ones, whatever the cores (tests of
    /// batches wider than the machine).
    #[cfg(test)]
    pub(crate) fn set_threads_unclamped(&mut self, threads: usize) {
        let d = self.p.domain.dim();
        self.workers = TrialWorker::spawn_n(threads - 1, &self.p, &self.coverage, d);
    }

    /// Trial windows refused so far because their predicted path left a state limit.
    pub fn windows_refused_by_limits(&self) -> usize {
        self.limit_refusals
    }

    /// When a stop rule ended exploration \[s\], if one did.
    pub fn stopped_at(&self) -> Option<f64> {
        self.stopped_at
    }

    /// Windows the guard has ended early so far.
    pub fn windows_cut(&self) -> usize {
        self.guard.cuts
    }

    /// The window guard (see [`Kle3Settings::window_guard`]) for the exploring control `u` at
    /// the measured state `x`: keeps `u` and returns `Exploring`, or ends the window, writes
    /// μ(x) into `u` and returns `Equilibrium`.
    fn guard(&mut self, x: &Vector, u: &mut Vector) -> Mode {
        let Some(v) = self.p.policy.lyapunov() else {
            return Mode::Exploring;
        };
        let g = &mut self.guard;
        if g.in_window && g.tau == self.win.tau {
            // What the last step added: measured V against the model's V under μ.
            g.excess += v.difference(x, &g.pred_mu);
        } else {
            g.in_window = true;
            g.tau = self.win.tau;
            g.excess = 0.0;
        }
        self.p.policy.control(x, &mut g.mu);
        if self.settings.planning_dt() == self.settings.dt {
            self.p.advance_with(x, u, &mut g.pred_u, &mut g.step);
            self.p.advance_with(x, &g.mu, &mut g.pred_mu, &mut g.step);
        } else {
            // The next control period, not a planning step.
            let (model, dt, int, n) = (
                self.p.model.as_ref(),
                self.settings.dt,
                self.p.integrator,
                self.p.substeps,
            );
            int.step_n(model, x, u, dt, n, &mut g.ws, &mut g.pred_u);
            int.step_n(model, x, &g.mu, dt, n, &mut g.ws, &mut g.pred_mu);
        }
        let next = v.difference(&g.pred_u, &g.pred_mu);
        let bound = self.win.beta * self.win.lambda;
        if g.excess + next > bound * (1.0 + 1e-12) {
            u.copy_from(&g.mu);
            g.in_window = false;
            g.cuts += 1;
            self.window_active = false;
            self.diag.window_cut = true;
            return Mode::Equilibrium;
        }
        Mode::Exploring
    }
}

#[cfg(test)]
mod mu_star_tests;
#[cfg(test)]
mod tests;
