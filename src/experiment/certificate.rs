//! The certified bound V(x(t)) − V_μ(x(t)) ≤ βλ (paper, Lyapunov attractiveness), checked step by
//! step inside each exploration window on the world. V_μ accumulates the rise V would have had
//! under μ from the actual state: once with the planning model's counterfactual (what a robot can
//! know, and what the window guard bounds: one control period on the model as the planner
//! integrates it) and once with the world's (what a simulation can know).

use kle3_core::{EquilibriumPolicy, Integrator, IntegratorWorkspace, Plant, Vector};

/// Running totals of the check over a run.
pub(super) struct CertificateCheck {
    /// V_μ(x) on the world's counterfactual, since the window started.
    v_mu: f64,
    /// βλ of the current window.
    window_bound: f64,
    /// Σ V(x⁺) − V(model(x, μ)) since the window started.
    excess_model: f64,
    /// Steps where the model-counterfactual excess passed βλ (beyond one step's model error).
    pub violations_model: usize,
    /// Steps where the world excess passed βλ.
    pub violations: usize,
    /// The largest (V − V_μ)/βλ on the world.
    pub worst_ratio: f64,
    /// The largest (V − V_μ) − βλ on the world.
    pub worst_overshoot: f64,
    /// Per window: (start time τ [s], βλ, the largest rise over V_μ on the model's
    /// counterfactual minus one step's model error, the largest rise over V_μ on the world's).
    pub windows: Vec<WindowCheck>,
    x_mu: Vector,
    m_mu: Vector,
    m_u: Vector,
    ws: IntegratorWorkspace,
}

/// The bound checked over one exploration window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowCheck {
    /// Start τ \[s\].
    pub tau: f64,
    /// The certified bound βλ (on the planning model).
    pub bound: f64,
    /// max over the window of Σ[V(x⁺) − V(model(x, μ))] less the last step's model error: what
    /// the window guard bounds by βλ from measured states.
    pub rise_model: f64,
    /// max over the window of V(x) − V_μ(x) with V_μ from the world's counterfactual under μ.
    pub rise_world: f64,
}

impl CertificateCheck {
    /// For a world with `nx` states.
    pub fn new(nx: usize) -> Self {
        Self {
            v_mu: 0.0,
            window_bound: 0.0,
            excess_model: 0.0,
            violations_model: 0,
            violations: 0,
            worst_ratio: 0.0,
            worst_overshoot: f64::NEG_INFINITY,
            windows: Vec::new(),
            x_mu: Vector::zeros(nx),
            m_mu: Vector::zeros(nx),
            m_u: Vector::zeros(nx),
            ws: IntegratorWorkspace::new(nx),
        }
    }

    /// One exploring step x → next under u (μ = μ(x)); `window_start` restarts the totals with
    /// the window's βλ `bound`. `model` is the planning model, `integrator` and `substeps` the
    /// planner's (its counterfactual is one control period by that integrator in as many
    /// substeps, as the window guard predicts it).
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        t: f64,
        window_start: bool,
        bound: f64,
        world: &dyn Plant,
        (model, integrator, substeps): (&dyn Plant, Integrator, usize),
        policy: &dyn EquilibriumPolicy,
        (x, mu, u, next): (&Vector, &Vector, &Vector, &Vector),
        dt: f64,
    ) {
        let v = |x: &Vector| policy.lyapunov().map_or(f64::NAN, |l| l.value(x));
        if window_start {
            self.v_mu = v(x);
            self.window_bound = bound;
            self.excess_model = 0.0;
            self.windows.push(WindowCheck {
                tau: t,
                bound,
                rise_model: f64::NEG_INFINITY,
                rise_world: f64::NEG_INFINITY,
            });
        }
        integrator.step_n(model, x, mu, dt, substeps, &mut self.ws, &mut self.m_mu);
        integrator.step_n(model, x, u, dt, substeps, &mut self.ws, &mut self.m_u);
        let v_next = v(next);
        self.excess_model += v_next - v(&self.m_mu);
        // The guard can only act on predictions: one step's model error is allowed.
        let last_error = (v_next - v(&self.m_u)).max(0.0);
        let wb = self.window_bound;
        if self.excess_model - wb - last_error > 1e-9 * (1.0 + wb.abs()) {
            self.violations_model += 1;
        }
        let model_rise = self.excess_model - last_error;
        world.step(x, mu, dt, &mut self.x_mu);
        self.v_mu += v(&self.x_mu) - v(x);
        let excess = v(next) - self.v_mu;
        if excess.is_finite() && wb > 0.0 {
            self.worst_ratio = self.worst_ratio.max(excess / wb);
            self.worst_overshoot = self.worst_overshoot.max(excess - wb);
        }
        if excess > wb * (1.0 + 1e-9) + 1e-12 {
            self.violations += 1;
        }
        if let Some(w) = self.windows.last_mut() {
            w.rise_model = w.rise_model.max(model_rise);
            w.rise_world = w.rise_world.max(excess);
        }
    }
}
