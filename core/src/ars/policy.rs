//! ARS's linear policy u = sat(M (y − ȳ) ⊘ σ_y) on the observed states y ⊂ x, as an
//! equilibrium policy, with a quadratic Lyapunov function from a model's linearisation.

use serde::{Deserialize, Serialize};

use crate::linalg::{Matrix, Vector};
use crate::lqr::{solve_continuous_lyapunov, LyapunovEquationError};
use crate::plant::{Bounds, Plant};
use crate::policy::{EquilibriumPolicy, Lyapunov, QuadraticLyapunov};

/// The `format` of a policy file this version reads and writes.
pub const POLICY_FORMAT: &str = "kle3-ars-linear-1";

/// The policy file `kle3 train` writes (JSON): M, the normaliser and what the policy sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// Always [`POLICY_FORMAT`].
    pub format: String,
    /// The plant's state names (length nx), to check the policy is used on the plant it was
    /// trained on.
    pub state_names: Vec<String>,
    /// The plant's control names (length nu).
    pub control_names: Vec<String>,
    /// The observed states y (names, a subset of `state_names`, length ny).
    pub observed: Vec<String>,
    /// M, row-major: nu rows of ny weights [control units per standard deviation].
    pub weights: Vec<Vec<f64>>,
    /// ȳ: the normaliser's mean of each observed state (length ny, state units).
    pub state_mean: Vec<f64>,
    /// σ_y: the normaliser's standard deviation of each observed state (length ny, > 0).
    pub state_std: Vec<f64>,
    /// Control bounds (length nu each).
    pub control_lower: Vec<f64>,
    /// Upper control bounds.
    pub control_upper: Vec<f64>,
    /// Where the trained policy holds the plant: the last state of an evaluation rollout from
    /// the training's initial state (length nx).
    pub equilibrium: Vec<f64>,
}

/// Why a policy file or its Lyapunov function was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArsPolicyError {
    /// The file's fields disagree with each other or with the plant.
    #[error("policy file: {0}")]
    Invalid(String),
    /// The closed loop on the model has no quadratic Lyapunov function.
    #[error("no Lyapunov function for the closed loop on the model: {0}")]
    Lyapunov(#[from] LyapunovEquationError),
    /// The model's observed states depend on a state the policy does not observe, so a
    /// function of the observed states alone certifies nothing.
    #[error(
        "the model's rate of `{row}` depends on `{column}` (∂f/∂x = {value:.3e}), which the \
         policy does not observe: a Lyapunov function of the observed states would not certify \
         the closed loop (fit the model without `{column}` among its inputs, or observe it)"
    )]
    Unobserved {
        /// The observed state whose rate depends on it.
        row: String,
        /// The unobserved state.
        column: String,
        /// The entry of A.
        value: f64,
    },
}

/// u = sat(K y + k₀) with K = M diag(1/σ_y), k₀ = −K ȳ, y the observed components of x.
#[derive(Debug, Clone)]
pub struct ArsLinearPolicy {
    nx: usize,
    /// Indices of the observed states in x (length ny).
    observed: Vec<usize>,
    /// K row-major (nu × ny).
    k: Vec<f64>,
    k0: Vector,
    bounds: Bounds,
    lyapunov: Option<ObservedLyapunov>,
}

/// V(x) = (y − y_e)ᵀ P (y − y_e) on the observed states.
#[derive(Debug, Clone)]
struct ObservedLyapunov {
    observed: Vec<usize>,
    v: QuadraticLyapunov,
}

impl ObservedLyapunov {
    fn y(&self, x: &Vector) -> Vector {
        Vector::from_iterator(self.observed.len(), self.observed.iter().map(|&i| x[i]))
    }
}

impl Lyapunov for ObservedLyapunov {
    fn value(&self, x: &Vector) -> f64 {
        self.v.value(&self.y(x))
    }
    fn difference(&self, a: &Vector, b: &Vector) -> f64 {
        self.v.difference(&self.y(a), &self.y(b))
    }
    fn gradient(&self, x: &Vector, grad: &mut Vector) {
        let mut gy = Vector::zeros(self.observed.len());
        self.v.gradient(&self.y(x), &mut gy);
        grad.fill(0.0);
        for (k, &i) in self.observed.iter().enumerate() {
            grad[i] = gy[k];
        }
    }
}

impl ArsLinearPolicy {
    /// The policy of a file, for a plant with these state and control names (the file's must be
    /// the same); no Lyapunov function yet.
    pub fn from_file(
        f: &PolicyFile,
        state_names: &[String],
        control_names: &[String],
    ) -> Result<Self, ArsPolicyError> {
        let bad = |m: String| Err(ArsPolicyError::Invalid(m));
        if f.format != POLICY_FORMAT {
            return bad(format!("format `{}`: expected `{POLICY_FORMAT}`", f.format));
        }
        if f.state_names != state_names || f.control_names != control_names {
            return bad(format!(
                "trained on a plant with states {:?} and controls {:?}; this plant has {:?} and {:?}",
                f.state_names, f.control_names, state_names, control_names
            ));
        }
        let (nx, nu, ny) = (state_names.len(), control_names.len(), f.observed.len());
        let mut observed = Vec::with_capacity(ny);
        for name in &f.observed {
            match state_names.iter().position(|s| s == name) {
                Some(i) => observed.push(i),
                None => return bad(format!("observed state `{name}` is not a state")),
            }
        }
        if f.weights.len() != nu || f.weights.iter().any(|r| r.len() != ny) {
            return bad(format!(
                "weights: expected {nu} rows of {ny} numbers (controls × observed states)"
            ));
        }
        for (what, v, n) in [
            ("state_mean", &f.state_mean, ny),
            ("state_std", &f.state_std, ny),
            ("control_lower", &f.control_lower, nu),
            ("control_upper", &f.control_upper, nu),
            ("equilibrium", &f.equilibrium, nx),
        ] {
            if v.len() != n {
                return bad(format!("{what}: expected {n} numbers, got {}", v.len()));
            }
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !f.weights.iter().all(|r| finite(r))
            || !finite(&f.state_mean)
            || !finite(&f.equilibrium)
            || !f.state_std.iter().all(|s| s.is_finite() && *s > 0.0)
        {
            return bad(
                "weights, state_mean and equilibrium must be finite and state_std > 0".into(),
            );
        }
        let bounds = Bounds::new(
            Vector::from_vec(f.control_lower.clone()),
            Vector::from_vec(f.control_upper.clone()),
        )
        .map_err(|e| ArsPolicyError::Invalid(format!("control bounds: {e}")))?;
        let mut k = vec![0.0; nu * ny];
        let mut k0 = Vector::zeros(nu);
        for (i, row) in f.weights.iter().enumerate() {
            for j in 0..ny {
                let kij = row[j] / f.state_std[j];
                k[i * ny + j] = kij;
                k0[i] -= kij * f.state_mean[j];
            }
        }
        Ok(Self {
            nx,
            observed,
            k,
            k0,
            bounds,
            lyapunov: None,
        })
    }

    /// The unsaturated gain ∂u/∂x (nu × nx; zero columns for unobserved states).
    pub fn gain(&self) -> Matrix {
        let (nu, ny) = (self.k0.len(), self.observed.len());
        let mut g = Matrix::zeros(nu, self.nx);
        for i in 0..nu {
            for (j, &c) in self.observed.iter().enumerate() {
                g[(i, c)] = self.k[i * ny + j];
            }
        }
        g
    }

    /// The observed states' indices in x.
    pub fn observed(&self) -> &[usize] {
        &self.observed
    }

    /// Adds V(x) = (y − y_e)ᵀP(y − y_e) for the closed loop on `model`: with A, B the model's
    /// Jacobians at (x_ref, μ(x_ref)) and A_y the observed rows and columns of A + B K,
    /// y_e = y_ref − A_y⁻¹ f_y(x_ref, μ(x_ref)) (one Newton step to the closed loop's
    /// equilibrium; exact for a linear model) and A_yᵀP + P A_y = −diag(1/σ_y²) (the Lyapunov
    /// equation, scaled so every observed state counts per standard deviation).
    ///
    /// What this certifies: exponential stability of y_e for the unsaturated linearisation of
    /// the closed loop on the model; V decreases along the model near y_e. What it does not:
    /// the world (the model is fitted), saturation, or the unobserved states (they may drift).
    /// Returns the equilibrium x_e (x_ref with y replaced by y_e).
    pub fn certify_on(
        &mut self,
        model: &dyn Plant,
        x_ref: &Vector,
        state_std: &[f64],
    ) -> Result<Vector, ArsPolicyError> {
        let (nx, nu, ny) = (self.nx, self.k0.len(), self.observed.len());
        let mut u = Vector::zeros(nu);
        self.control(x_ref, &mut u);
        let (mut fx, mut fu) = (Matrix::zeros(nx, nx), Matrix::zeros(nx, nu));
        model.jacobians(x_ref, &u, &mut fx, &mut fu);
        let mut f = Vector::zeros(nx);
        model.dynamics(x_ref, &u, &mut f);
        let obs = &self.observed;
        let names = &model.dims().state_names;
        for &r in obs {
            for c in (0..nx).filter(|c| !obs.contains(c)) {
                if fx[(r, c)].abs() > 1e-9 * (1.0 + fx.amax()) {
                    return Err(ArsPolicyError::Unobserved {
                        row: names[r].clone(),
                        column: names[c].clone(),
                        value: fx[(r, c)],
                    });
                }
            }
        }
        let acl = fx + fu * self.gain();
        let ay = Matrix::from_fn(ny, ny, |i, j| acl[(obs[i], obs[j])]);
        let fy = Vector::from_iterator(ny, obs.iter().map(|&i| f[i]));
        let step = ay.clone().lu().solve(&fy).ok_or(ArsPolicyError::Lyapunov(
            LyapunovEquationError::NotStable {
                reason: "undefined (A_y is singular)",
                max_real_part: crate::lqr::max_real_part(&ay),
            },
        ))?;
        let q = Matrix::from_diagonal(&Vector::from_iterator(
            ny,
            state_std.iter().map(|s| 1.0 / (s * s)),
        ));
        let p = solve_continuous_lyapunov(&ay, &q)?;
        let mut xe = x_ref.clone();
        for (k, &i) in obs.iter().enumerate() {
            xe[i] -= step[k];
        }
        let ye = Vector::from_iterator(ny, obs.iter().map(|&i| xe[i]));
        self.lyapunov = Some(ObservedLyapunov {
            observed: obs.clone(),
            v: QuadraticLyapunov::new(p, ye),
        });
        Ok(xe)
    }

    fn unsaturated(&self, i: usize, x: &Vector) -> f64 {
        let ny = self.observed.len();
        let row = &self.k[i * ny..(i + 1) * ny];
        self.k0[i]
            + row
                .iter()
                .zip(&self.observed)
                .map(|(k, &c)| k * x[c])
                .sum::<f64>()
    }
}

impl EquilibriumPolicy for ArsLinearPolicy {
    fn nx(&self) -> usize {
        self.nx
    }
    fn nu(&self) -> usize {
        self.k0.len()
    }
    fn control(&self, x: &Vector, u: &mut Vector) {
        for i in 0..self.k0.len() {
            u[i] = self.unsaturated(i, x);
        }
        self.bounds.clamp(u);
    }
    fn jacobian(&self, x: &Vector, mu_x: &mut Matrix) {
        mu_x.fill(0.0);
        let ny = self.observed.len();
        for i in 0..self.k0.len() {
            let ui = self.unsaturated(i, x);
            if ui < self.bounds.lower[i] || ui > self.bounds.upper[i] {
                continue;
            }
            for (j, &c) in self.observed.iter().enumerate() {
                mu_x[(i, c)] = self.k[i * ny + j];
            }
        }
    }
    fn lyapunov(&self) -> Option<&dyn Lyapunov> {
        self.lyapunov.as_ref().map(|l| l as &dyn Lyapunov)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jacobian::central_difference;
    use crate::linear::LinearPlant;

    fn file() -> PolicyFile {
        PolicyFile {
            format: POLICY_FORMAT.into(),
            state_names: vec!["p".into(), "v".into(), "free".into()],
            control_names: vec!["f".into()],
            observed: vec!["p".into(), "v".into()],
            weights: vec![vec![-2.0, -1.5]],
            state_mean: vec![0.1, 0.0],
            state_std: vec![0.5, 2.0],
            control_lower: vec![-3.0],
            control_upper: vec![3.0],
            equilibrium: vec![0.0, 0.0, 0.0],
        }
    }
    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_policy_jacobian_matches_finite_differences() {
        let pol = ArsLinearPolicy::from_file(&file(), &names(&["p", "v", "free"]), &names(&["f"]))
            .unwrap();
        let x = Vector::from_vec(vec![0.3, -0.2, 7.0]);
        let mut j = Matrix::zeros(1, 3);
        pol.jacobian(&x, &mut j);
        let mut fd = Matrix::zeros(1, 3);
        central_difference(|x, u| pol.control(x, u), &x, &mut fd);
        assert!((j - fd).amax() < 1e-8);
        // u = M (y − ȳ)/σ: −2·(0.3 − 0.1)/0.5 − 1.5·(−0.2)/2 = −0.65
        let mut u = Vector::zeros(1);
        pol.control(&x, &mut u);
        assert!((u[0] + 0.65).abs() < 1e-14);
    }

    #[test]
    fn the_lyapunov_function_decreases_along_the_linear_closed_loop() {
        // a double integrator with a free third state: ṗ = v, v̇ = f, ḟree = 0
        let a = Matrix::from_row_slice(3, 3, &[0., 1., 0., 0., 0., 0., 0., 0., 0.]);
        let b = Matrix::from_row_slice(3, 1, &[0., 1., 0.]);
        let model = LinearPlant::new(a, b).unwrap();
        let wrong =
            ArsLinearPolicy::from_file(&file(), &names(&["x0", "x1", "x2"]), &names(&["u0"]))
                .unwrap_err();
        assert!(
            matches!(wrong, ArsPolicyError::Invalid(_)),
            "another plant's names"
        );
        let mut f = file();
        f.state_names = names(&["x0", "x1", "x2"]);
        f.control_names = names(&["u0"]);
        f.observed = names(&["x0", "x1"]);
        let mut pol2 = ArsLinearPolicy::from_file(&f, &f.state_names, &f.control_names).unwrap();
        let xe = pol2
            .certify_on(&model, &Vector::zeros(3), &f.state_std)
            .unwrap();
        // closed loop: v̇ = −4(p − 0.1) − 0.75 v ⇒ p_e = 0.1
        assert!((xe[0] - 0.1).abs() < 1e-12 && xe[1].abs() < 1e-12);
        let v = pol2.lyapunov().unwrap();
        let mut x = Vector::from_vec(vec![0.5, 0.3, 4.0]);
        let mut u = Vector::zeros(1);
        for _ in 0..200 {
            pol2.control(&x, &mut u);
            let mut xd = Vector::zeros(3);
            model.dynamics(&x, &u, &mut xd);
            let mut g = Vector::zeros(3);
            v.gradient(&x, &mut g);
            assert!(g.dot(&xd) < 0.0, "V̇ < 0 away from x_e");
            x += xd * 0.01;
        }
    }

    #[test]
    fn a_model_that_depends_on_an_unobserved_state_is_refused_by_name() {
        let a = Matrix::from_row_slice(3, 3, &[0., 1., 0., 0., 0., 0.5, 0., 0., 0.]);
        let b = Matrix::from_row_slice(3, 1, &[0., 1., 0.]);
        let model = LinearPlant::new(a, b).unwrap();
        let mut f = file();
        f.state_names = names(&["x0", "x1", "x2"]);
        f.control_names = names(&["u0"]);
        f.observed = names(&["x0", "x1"]);
        let mut pol = ArsLinearPolicy::from_file(&f, &f.state_names, &f.control_names).unwrap();
        let e = pol
            .certify_on(&model, &Vector::zeros(3), &f.state_std)
            .unwrap_err();
        assert!(e.to_string().contains("`x1` depends on `x2`"), "{e}");
    }
}
