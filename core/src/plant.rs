//! The `Plant` role: a control-affine model ẋ = f(x, u) = g(x) + h(x)u.

use crate::integrate::{Integrator, IntegratorWorkspace};
use crate::jacobian::central_difference_jacobians;
use crate::linalg::{Matrix, Vector};

/// Sizes and names of a plant's state and control.
#[derive(Debug, Clone, PartialEq)]
pub struct Dims {
    /// State dimension nx.
    pub nx: usize,
    /// Control dimension nu.
    pub nu: usize,
    /// One name per state component (length nx), used for CSV columns and error messages.
    pub state_names: Vec<String>,
    /// One name per control component (length nu).
    pub control_names: Vec<String>,
    /// For a second-order (mechanical) plant whose state is x = (q, v): the number of
    /// position coordinates nq (the first nq components of x; v is the rest). `None` for a
    /// general first-order plant. Semi-implicit Euler needs it.
    pub nq: Option<usize>,
    /// The unit of each state component (length nx; `""` when unknown), for plots and reports:
    /// `m`, `rad`, `m/s`, `rad/s`, …
    pub state_units: Vec<String>,
    /// The unit of each control component (length nu; `""` when unknown).
    pub control_units: Vec<String>,
}

impl Dims {
    /// Dimensions with generic names `x0, x1, …` and `u0, u1, …`.
    pub fn new(nx: usize, nu: usize) -> Self {
        Self {
            nx,
            nu,
            state_names: (0..nx).map(|i| format!("x{i}")).collect(),
            control_names: (0..nu).map(|i| format!("u{i}")).collect(),
            nq: None,
            state_units: vec![String::new(); nx],
            control_units: vec![String::new(); nu],
        }
    }

    /// Dimensions from explicit names (nx = `states.len()`, nu = `controls.len()`).
    pub fn named<S: Into<String>>(
        states: impl IntoIterator<Item = S>,
        controls: impl IntoIterator<Item = S>,
    ) -> Self {
        let state_names: Vec<String> = states.into_iter().map(Into::into).collect();
        let control_names: Vec<String> = controls.into_iter().map(Into::into).collect();
        Self {
            nx: state_names.len(),
            nu: control_names.len(),
            state_units: vec![String::new(); state_names.len()],
            control_units: vec![String::new(); control_names.len()],
            state_names,
            control_names,
            nq: None,
        }
    }

    /// With units for the states and controls (each list as long as the names; panics
    /// otherwise — a programming error of the plant that calls it).
    pub fn with_units<S: Into<String>>(
        mut self,
        states: impl IntoIterator<Item = S>,
        controls: impl IntoIterator<Item = S>,
    ) -> Self {
        let su: Vec<String> = states.into_iter().map(Into::into).collect();
        let cu: Vec<String> = controls.into_iter().map(Into::into).collect();
        assert!(
            su.len() == self.nx && cu.len() == self.nu,
            "one unit per component"
        );
        self.state_units = su;
        self.control_units = cu;
        self
    }

    /// Marks the state as x = (q, v) with `nq` position coordinates (needs `nq ≤ nx`).
    pub fn second_order(mut self, nq: usize) -> Self {
        assert!(nq <= self.nx, "nq = {nq} exceeds nx = {}", self.nx);
        self.nq = Some(nq);
        self
    }
}

/// A vector given to a plant has the wrong length.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what}: expected length {expected}, got {got}")]
pub struct DimensionError {
    /// What the vector is (`"x"`, `"u"`, `"x0"`, …).
    pub what: String,
    /// The length the plant expects.
    pub expected: usize,
    /// The length given.
    pub got: usize,
}

/// Checks that `v` has length `expected`.
pub fn check_len(what: &str, v: &Vector, expected: usize) -> Result<(), DimensionError> {
    if v.len() != expected {
        return Err(DimensionError {
            what: what.into(),
            expected,
            got: v.len(),
        });
    }
    Ok(())
}

/// Why a pair of bounds was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundsError {
    /// Lower and upper have different lengths.
    #[error("bounds: lower has length {lower} but upper has length {upper}")]
    Length { lower: usize, upper: usize },
    /// A bound is NaN.
    #[error("bounds[{index}] is NaN")]
    NaN { index: usize },
    /// lower > upper on an axis.
    #[error("bounds[{index}] is inverted: lower {lower} > upper {upper}")]
    Inverted {
        index: usize,
        lower: f64,
        upper: f64,
    },
}

/// Box bounds `lower ≤ u ≤ upper` (per component; ±∞ for an unbounded side). Units of u.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// Lower bounds (length nu).
    pub lower: Vector,
    /// Upper bounds (length nu).
    pub upper: Vector,
}

impl Bounds {
    /// Bounds from lower and upper vectors; refuses mismatched lengths, NaN and lower > upper.
    pub fn new(lower: Vector, upper: Vector) -> Result<Self, BoundsError> {
        if lower.len() != upper.len() {
            return Err(BoundsError::Length {
                lower: lower.len(),
                upper: upper.len(),
            });
        }
        for i in 0..lower.len() {
            if lower[i].is_nan() || upper[i].is_nan() {
                return Err(BoundsError::NaN { index: i });
            }
            if lower[i] > upper[i] {
                return Err(BoundsError::Inverted {
                    index: i,
                    lower: lower[i],
                    upper: upper[i],
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// No bounds on `n` components.
    pub fn unbounded(n: usize) -> Self {
        Self {
            lower: Vector::from_element(n, f64::NEG_INFINITY),
            upper: Vector::from_element(n, f64::INFINITY),
        }
    }

    /// `−limit ≤ uᵢ ≤ limit` on `n` components (`limit ≥ 0`).
    pub fn symmetric(n: usize, limit: f64) -> Result<Self, BoundsError> {
        Self::new(
            Vector::from_element(n, -limit),
            Vector::from_element(n, limit),
        )
    }

    /// Number of components.
    pub fn len(&self) -> usize {
        self.lower.len()
    }

    /// True when there are no components.
    pub fn is_empty(&self) -> bool {
        self.lower.is_empty()
    }

    /// Clamps `u` into the box, in place.
    pub fn clamp(&self, u: &mut Vector) {
        // Slices, not indexing: this runs a few hundred times per control cycle.
        for ((ui, lo), hi) in u
            .as_mut_slice()
            .iter_mut()
            .zip(self.lower.as_slice())
            .zip(self.upper.as_slice())
        {
            *ui = ui.clamp(*lo, *hi);
        }
    }

    /// True when `lower ≤ u ≤ upper` on every component.
    pub fn contains(&self, u: &Vector) -> bool {
        (0..u.len()).all(|i| u[i] >= self.lower[i] && u[i] <= self.upper[i])
    }

    /// True when every component is unbounded on both sides.
    pub fn is_unbounded(&self) -> bool {
        self.lower.iter().all(|l| *l == f64::NEG_INFINITY)
            && self.upper.iter().all(|u| *u == f64::INFINITY)
    }
}

/// A control-affine dynamical system ẋ = f(x, u) = g(x) + h(x)u, used both as the simulated
/// world and as the controller's planning model.
///
/// x has length `dims().nx`, u has length `dims().nu`; time is in seconds. Implementations may
/// assume the vectors and matrices they are given have the right sizes (entry points that take
/// user input check them with [`check_len`]); the hot-path methods must not allocate.
pub trait Plant: Send + Sync {
    /// Sizes and names of x and u.
    fn dims(&self) -> &Dims;

    /// Box bounds on u (actuator saturation).
    fn control_bounds(&self) -> &Bounds;

    /// Writes ẋ = f(x, u) (length nx) into `xdot`.
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector);

    /// Writes the Jacobians f_x = ∂f/∂x (nx×nx) and f_u = ∂f/∂u = h(x) (nx×nu) at (x, u).
    ///
    /// The default uses central differences ([`central_difference_jacobians`]), which allocates
    /// scratch vectors; plants on a hot path (a planning model) should give exact ones.
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        central_difference_jacobians(self, x, u, fx, fu);
    }

    /// [`Plant::jacobians`] at (x, u) when ẋ = f(x, u) (length nx) is already known — the
    /// planner's adjoint has it from the rollout's integrator stages. The default ignores
    /// `xdot`; a plant whose Jacobians need f itself (a rigid body's q̈ for the RNEA
    /// derivatives) may use it instead of evaluating f again.
    fn jacobians_with_derivative(
        &self,
        x: &Vector,
        u: &Vector,
        xdot: &Vector,
        fx: &mut Matrix,
        fu: &mut Matrix,
    ) {
        let _ = xdot;
        self.jacobians(x, u, fx, fu);
    }

    /// Position limits of the robot as (state index, lower, upper), e.g. a URDF's joint limits:
    /// an experiment keeps every exploration window's predicted path inside them. Default: none.
    fn state_limits(&self) -> Vec<(usize, f64, f64)> {
        Vec::new()
    }

    /// True when f_x and f_u do not depend on (x, u) (linear plants): callers may then evaluate
    /// [`Plant::jacobians`] once and reuse them.
    fn has_constant_jacobians(&self) -> bool {
        false
    }

    /// Writes the control matrix h(x) (nx×nu). For a control-affine plant this is f_u at any u;
    /// the default evaluates [`Plant::jacobians`] at u = 0.
    fn control_matrix(&self, x: &Vector, h: &mut Matrix) {
        let d = self.dims();
        let mut fx = Matrix::zeros(d.nx, d.nx);
        self.jacobians(x, &Vector::zeros(d.nu), &mut fx, h);
    }

    /// Integrator steps per control period that [`Plant::step`] takes (a stiff model, e.g. soft
    /// ground contact, needs several); the planner integrates its model with as many unless
    /// `explore.substeps` says otherwise, so that it predicts what `step` does. Default 1.
    fn substeps(&self) -> usize {
        1
    }

    /// Advances the state by `dt` seconds under a constant control u, writing x(t + dt) into
    /// `next`. The default is [`Plant::substeps`] classical RK4 steps of dt/substeps
    /// (allocates a workspace; hot loops use [`Integrator::step_n`] with their own
    /// [`IntegratorWorkspace`]).
    fn step(&self, x: &Vector, u: &Vector, dt: f64, next: &mut Vector) {
        let mut ws = IntegratorWorkspace::new(self.dims().nx);
        Integrator::Rk4.step_n(self, x, u, dt, self.substeps(), &mut ws, next);
    }
}

/// Checks that x and u have the plant's dimensions.
pub fn check_state_control(
    plant: &(impl Plant + ?Sized),
    x: &Vector,
    u: &Vector,
) -> Result<(), DimensionError> {
    let d = plant.dims();
    check_len("x", x, d.nx)?;
    check_len("u", u, d.nu)
}
