//! Settings of the KL-E3 controller: one flat struct, a documented default per field, `validate()`.

use serde::{Deserialize, Serialize};

use crate::integrate::Integrator;

/// How τ (the start of an exploratory window) is chosen.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum TauRule {
    /// τ = argmin over the horizon of MIG(t) + penalty·(t − tᵢ)^power.
    #[default]
    Argmin,
    /// τ = tᵢ (explore now or not at all).
    Now,
}

/// How the control is applied inside a window.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum WindowControl {
    /// u = sat(μ(x(t)) + δμ⋆(τ)): the deviation planned at τ, on top of the feedback.
    #[default]
    Feedback,
    /// u = μ⋆(τ), the value planned at τ, held (open loop inside the window).
    Hold,
}

/// How μ⋆ is computed.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum QpMethod {
    /// Exact without a solver when R is diagonal (the clamp, with the Lyapunov cap by its
    /// multiplier: [`super::clamp_with_cap`]), clarabel otherwise.
    #[default]
    Auto,
    /// Always clarabel.
    Clarabel,
}

/// Settings of [`super::Kle3Controller`]. Times in seconds.
#[derive(
    Debug,
    Clone,
    PartialEq,
    Serialize,
    Deserialize,
    documented::DocumentedFields,
    schemars::JsonSchema,
)]
#[serde(deny_unknown_fields, default)]
pub struct Kle3Settings {
    /// Control period dt \[s\], and the planning step unless `plan_dt` is set. Default 0.01.
    pub dt: f64,
    /// Planning step \[s\]: the model is integrated with this step over the horizon, and τ and λ
    /// are whole multiples of it. A whole multiple of dt (≥ dt). `None` (default): dt. A coarser
    /// step makes a cycle on a nonlinear model cheaper in proportion, at the integrator's
    /// accuracy at that step (the README's speed section measures it for the cart); the
    /// certified β·λ then holds for the model integrated at this step.
    pub plan_dt: Option<f64>,
    /// Planning horizon T \[s\]; H = round(T/plan_dt) steps. Default 0.2.
    pub horizon: f64,
    /// Memory window t_r \[s\] of past visited points used in q; round(t_r/dt) points. Default 0.2.
    pub memory: f64,
    /// Integrator of the planning rollout (`euler` or `rk4`). Default rk4. `euler` evaluates the
    /// model (and, in the adjoint, its Jacobians) once per planning step instead of four times:
    /// on a nonlinear model a cycle about 3.5× cheaper, at first-order accuracy (`kle3 bench`
    /// measures it against RK4 at dt; the README's speed section gives it for the cart); the
    /// certified β·λ then holds for the model as Euler integrates it.
    pub integrator: Integrator,
    /// Integrator steps per planning step (each plan_dt/substeps long; the window guard's
    /// one-control-period prediction takes as many of dt/substeps). `None` (default): the
    /// planning model's own [`crate::Plant::substeps`] — e.g. a rigid body with soft contacts
    /// takes its `contact.substeps` — so the planner predicts what the model's `step` does.
    /// Between 1 and 1000.
    pub substeps: Option<usize>,
    /// For a linear planning model under an affine μ (an LQR): predict the free steps (under μ,
    /// while it does not saturate) as x_{k+n} = Aⁿ x_k + d_n from a table of the closed loop's
    /// powers, each state independent of the previous one, and take ρ_k = Aᵀρ_{k+1} + … in the
    /// adjoint — instead of one step after another. The same maps in exact arithmetic, ≈ 1e-15
    /// relative apart in floating point (so a chaotic closed loop's runs differ from those
    /// without it). Since the free steps carry x in registers it no longer pays: on the cart
    /// experiment a cycle costs about as much with it, or more (README, Speed). Ignored for
    /// other models and policies. Default false.
    pub closed_loop: bool,
    /// Threads of the planner (between 1 and 64): with n > 1, n − 1 worker threads run the
    /// next λ line-search trials while the calling thread runs one (the results read in the
    /// order of λ); on a model whose Jacobians vary they compute the adjoint's Jacobians of
    /// the early steps while the rollout runs and the backward pass comes down, and on one
    /// whose Jacobians are constant the first forms three quarters of the nominal rollout's
    /// D_KL kernel columns while the rollout runs and after it — the same
    /// windows, J, ρ and diagnostics bit for bit as with 1 (tested), in less wall time. The
    /// workers spin while a cycle plans and for 20 ms after it (yielding to anything
    /// else runnable), then park: a loop that plans every control period holds n − 1 cores.
    /// At most the cores the process may run on; `kle3 run` gives its concurrent trials the
    /// cores first. Worth it only with a free core per worker (README, Speed). Default 1.
    pub threads: usize,
    /// Number N of uniform samples of the search domain per cycle. Default 50.
    pub samples: usize,
    /// Keep the first set of samples for every cycle instead of redrawing. Default false.
    pub fixed_samples: bool,
    /// Seed of the sample generator (SplitMix64, [`crate::splitmix`]): the same seed gives the
    /// same samples on every machine. Default 0.
    pub seed: u64,
    /// Relative floor added to p̃ before normalising (ε·max p̃). Default 1e-6.
    pub p_floor: f64,
    /// KL weight w₀ (dimensionless multiplier of D_KL). Default 1.
    pub kl_weight: f64,
    /// Per-cycle decay γ of the KL weight: w_i = w₀·γ^(i+1) (1 = no decay). Default 1.
    pub kl_decay: f64,
    /// Weight of the quadratic domain barrier on predicted points (0 = off). Default 0.
    pub barrier_weight: f64,
    /// Optional cap on the Lyapunov rate V_x h (u − μ) ≤ β_max [units of V per second]. Default none.
    pub beta_max: Option<f64>,
    /// How μ⋆ is computed. Default auto.
    pub qp: QpMethod,
    /// How τ is chosen. Default argmin.
    pub tau_rule: TauRule,
    /// SAC-style time penalty weight on (t − tᵢ)^power added to MIG when choosing τ. Default 0.
    pub tau_penalty: f64,
    /// Power of the time penalty. Default 1.
    pub tau_penalty_power: f64,
    /// First window length λ₀ tried by the line search \[s\]. Default 0.05.
    pub lambda0: f64,
    /// Largest window length λ_max \[s\]. Default 0.1.
    pub lambda_max: f64,
    /// Line-search shrink factor ω ∈ (0, 1). Default 0.5.
    pub omega: f64,
    /// Line-search iterations k_max. Default 8.
    pub k_max: usize,
    /// Armijo constant c ≥ 0: accept when J(λ) − J(0) < c·λ·MIG(τ) (0 = any decrease). Default 0.
    pub armijo: f64,
    /// Control inside a window. Default feedback.
    pub window_control: WindowControl,
    /// MIG(τ) must be below −mig_threshold to try a window. Default 0.
    pub mig_threshold: f64,
    /// End a window early when the rise of V it caused so far on the measured states,
    /// Σₖ [V(xₖ₊₁) − V(Φ(xₖ, μ(xₖ)))], plus the model's prediction of the next step's would
    /// exceed βλ. βλ is certified for the planning model; the guard carries the bound to the real
    /// system up to one step's model error. Needs a Lyapunov function (no-op without). Default true.
    pub window_guard: bool,
    /// Stop rule: exploration ends for good (μ only from then on) at the first planning cycle
    /// whose largest importance p̃ over the samples is below this value (the importance's
    /// units: for the GP's linear independence, those of its signal variance). Default none.
    pub stop_importance: Option<f64>,
    /// Stop rule: no window starts at or after this time \[s\] (one that started before runs
    /// to its end; exploration then stops for good). Default none.
    pub stop_after: Option<f64>,
}

impl Default for Kle3Settings {
    fn default() -> Self {
        Self {
            dt: 0.01,
            plan_dt: None,
            horizon: 0.2,
            memory: 0.2,
            integrator: Integrator::Rk4,
            substeps: None,
            closed_loop: false,
            threads: 1,
            samples: 50,
            fixed_samples: false,
            seed: 0,
            p_floor: 1e-6,
            kl_weight: 1.0,
            kl_decay: 1.0,
            barrier_weight: 0.0,
            beta_max: None,
            qp: QpMethod::Auto,
            tau_rule: TauRule::Argmin,
            tau_penalty: 0.0,
            tau_penalty_power: 1.0,
            lambda0: 0.05,
            lambda_max: 0.1,
            omega: 0.5,
            k_max: 8,
            armijo: 0.0,
            window_control: WindowControl::Feedback,
            mig_threshold: 0.0,
            window_guard: true,
            stop_importance: None,
            stop_after: None,
        }
    }
}

/// A setting out of range: names the field, its value and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("setting `{field}` = {value}: expected {expected}")]
pub struct SettingsError {
    /// Field name as in the config.
    pub field: &'static str,
    /// The value given.
    pub value: String,
    /// What was expected.
    pub expected: std::borrow::Cow<'static, str>,
}

impl Kle3Settings {
    /// The planning step: `plan_dt`, or dt.
    pub fn planning_dt(&self) -> f64 {
        self.plan_dt.unwrap_or(self.dt)
    }
    /// Number of planning steps H = round(T/plan_dt).
    pub fn horizon_steps(&self) -> usize {
        (self.horizon / self.planning_dt()).round() as usize
    }
    /// Number of remembered points round(t_r/dt).
    pub fn memory_points(&self) -> usize {
        (self.memory / self.dt).round() as usize
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        fn err(
            field: &'static str,
            value: impl ToString,
            expected: impl Into<std::borrow::Cow<'static, str>>,
        ) -> Result<(), SettingsError> {
            Err(SettingsError {
                field,
                value: value.to_string(),
                expected: expected.into(),
            })
        }
        // The planning step and where it comes from, for the fields bounded by it.
        let step = match self.plan_dt {
            Some(p) => format!("plan_dt = {p} s"),
            None => format!("dt = {} s", self.dt),
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !pos(self.dt) {
            return err("dt", self.dt, "a finite value > 0");
        }
        if let Some(p) = self.plan_dt {
            let ratio = p / self.dt;
            if !pos(p) || ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
                return err("plan_dt", p, "a whole multiple of dt (≥ dt)");
            }
        }
        // At least one planning step (it is then rounded to whole steps): 0.6 of a step used to
        // pass as one step while the message said "≥ the planning step".
        if !pos(self.horizon) || self.horizon < self.planning_dt() * (1.0 - 1e-9) {
            return err(
                "horizon",
                self.horizon,
                format!("a finite value ≥ the planning step ({step})"),
            );
        }
        if !nonneg(self.memory) {
            return err("memory", self.memory, "a finite value ≥ 0");
        }
        if self.integrator == Integrator::SemiImplicitEuler {
            return err("integrator", "semi_implicit_euler", "`euler` or `rk4` for the planning rollout (its discrete adjoint is implemented for these)");
        }
        if let Some(n) = self.substeps {
            if !(1..=1000).contains(&n) {
                return err("substeps", n, "an integer from 1 to 1000");
            }
        }
        if !(1..=64).contains(&self.threads) {
            return err("threads", self.threads, "an integer from 1 to 64");
        }
        if self.samples == 0 {
            return err("samples", self.samples, "at least 1");
        }
        if !(self.p_floor.is_finite() && self.p_floor > 0.0) {
            return err("p_floor", self.p_floor, "a finite value > 0");
        }
        if !nonneg(self.kl_weight) {
            return err("kl_weight", self.kl_weight, "a finite value ≥ 0");
        }
        if !(self.kl_decay.is_finite() && self.kl_decay > 0.0 && self.kl_decay <= 1.0) {
            return err("kl_decay", self.kl_decay, "a value in (0, 1]");
        }
        if !nonneg(self.barrier_weight) {
            return err("barrier_weight", self.barrier_weight, "a finite value ≥ 0");
        }
        if let Some(b) = self.beta_max {
            if !nonneg(b) {
                return err("beta_max", b, "a finite value ≥ 0");
            }
        }
        if !nonneg(self.tau_penalty) {
            return err("tau_penalty", self.tau_penalty, "a finite value ≥ 0");
        }
        if !pos(self.tau_penalty_power) {
            return err(
                "tau_penalty_power",
                self.tau_penalty_power,
                "a finite value > 0",
            );
        }
        if !pos(self.lambda0) {
            return err("lambda0", self.lambda0, "a finite value > 0");
        }
        if !pos(self.lambda_max) || self.lambda_max < self.planning_dt() {
            return err(
                "lambda_max",
                self.lambda_max,
                format!("a finite value ≥ the planning step ({step})"),
            );
        }
        if !(self.omega > 0.0 && self.omega < 1.0) {
            return err("omega", self.omega, "a value in (0, 1)");
        }
        if self.k_max == 0 {
            return err("k_max", self.k_max, "at least 1");
        }
        if !nonneg(self.armijo) {
            return err("armijo", self.armijo, "a finite value ≥ 0");
        }
        if let Some(v) = self.stop_importance.filter(|v| !nonneg(*v)) {
            return err("stop_importance", v, "a finite value ≥ 0");
        }
        if let Some(v) = self.stop_after.filter(|v| !nonneg(*v)) {
            return err("stop_after", v, "a finite time ≥ 0 [s]");
        }
        if !nonneg(self.mig_threshold) {
            return err("mig_threshold", self.mig_threshold, "a finite value ≥ 0");
        }
        Ok(())
    }
}
