//! Small plants and builders shared by the controller tests.
#![allow(dead_code)]

use kle3_core::explore::{Kle3Controller, Kle3Settings, SearchDomain};
use kle3_core::{Bounds, Dims, LinearPlant, LqrPolicy, Matrix, Plant, QuadraticCost, Vector};

/// Two coupled nonlinear pendulums on a cart-like base, x = (q1, q2, v1, v2), u = (u1, u2):
/// v̇1 = −sin q1 + 0.3 sin(q2 − q1) − 0.1 v1 + u1 (1 + 0.2 cos q2), v̇2 = −sin q2 − 0.3 sin(q2 − q1) + u2.
/// Control-affine; exact Jacobians, or central differences (the trait default) with `fd_jacobians`.
#[derive(Clone)]
pub struct TwoPendulums {
    pub dims: Dims,
    pub bounds: Bounds,
    pub fd_jacobians: bool,
    /// What [`Plant::substeps`] returns (1 unless a test sets it).
    pub substeps: usize,
}

impl TwoPendulums {
    pub fn new(limit: f64) -> Self {
        Self {
            dims: Dims::named(["q1", "q2", "v1", "v2"], ["u1", "u2"]).second_order(2),
            bounds: Bounds::symmetric(2, limit).unwrap(),
            fd_jacobians: false,
            substeps: 1,
        }
    }
}

impl Plant for TwoPendulums {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn substeps(&self) -> usize {
        self.substeps
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let (q1, q2, v1, v2) = (x[0], x[1], x[2], x[3]);
        xdot[0] = v1;
        xdot[1] = v2;
        xdot[2] = -q1.sin() + 0.3 * (q2 - q1).sin() - 0.1 * v1 + u[0] * (1.0 + 0.2 * q2.cos());
        xdot[3] = -q2.sin() - 0.3 * (q2 - q1).sin() + u[1];
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        if self.fd_jacobians {
            return kle3_core::central_difference_jacobians(self, x, u, fx, fu);
        }
        let (q1, q2) = (x[0], x[1]);
        let c21 = (q2 - q1).cos();
        fx.fill(0.0);
        fx[(0, 2)] = 1.0;
        fx[(1, 3)] = 1.0;
        fx[(2, 0)] = -q1.cos() - 0.3 * c21;
        fx[(2, 1)] = 0.3 * c21 - 0.2 * u[0] * q2.sin();
        fx[(2, 2)] = -0.1;
        fx[(3, 0)] = 0.3 * c21;
        fx[(3, 1)] = -q2.cos() - 0.3 * c21;
        fu.fill(0.0);
        fu[(2, 0)] = 1.0 + 0.2 * q2.cos();
        fu[(3, 1)] = 1.0;
    }
}

/// A planar double integrator x = (px, py, vx, vy), u = (ax, ay), |u| ≤ limit.
pub fn double_integrator_2d(limit: f64) -> LinearPlant {
    let mut a = Matrix::zeros(4, 4);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    let b = Matrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
    LinearPlant::new(a, b)
        .unwrap()
        .with_dims(Dims::named(["px", "py", "vx", "vy"], ["ax", "ay"]).second_order(2))
        .unwrap()
        .with_bounds(Bounds::symmetric(2, limit).unwrap())
        .unwrap()
}

/// LQR about the origin for a plant, with the plant's bounds.
pub fn lqr(plant: &dyn Plant, q: f64, r: f64) -> LqrPolicy {
    let d = plant.dims();
    LqrPolicy::about(
        plant,
        &Vector::zeros(d.nx),
        &Vector::zeros(d.nu),
        &(Matrix::identity(d.nx, d.nx) * q),
        &(Matrix::identity(d.nu, d.nu) * r),
    )
    .unwrap()
}

/// ℓ = ½ q ‖x‖² + ½ r ‖u‖², m = ½ qf ‖x‖².
pub fn quad_cost(nx: usize, nu: usize, q: f64, r: f64, qf: f64) -> QuadraticCost {
    QuadraticCost::new(
        Matrix::identity(nx, nx) * q,
        Matrix::identity(nu, nu) * r,
        Matrix::identity(nx, nx) * qf,
        Vector::zeros(nx),
        Vector::zeros(nu),
    )
    .unwrap()
}

/// A controller over `plant` with LQR, quadratic cost, the given domain names (each in [−1, 1]),
/// Σ = sigma·I and R = r·I.
pub fn controller<P: Plant + Clone + 'static>(
    plant: &P,
    domain: &[&str],
    sigma: f64,
    r: f64,
    settings: Kle3Settings,
) -> Kle3Controller {
    controller_with_lqr(plant, domain, sigma, r, 1.0, settings)
}

/// As [`controller`], with LQR weights Q = q_lqr·I, R = I.
pub fn controller_with_lqr<P: Plant + Clone + 'static>(
    plant: &P,
    domain: &[&str],
    sigma: f64,
    r: f64,
    q_lqr: f64,
    settings: Kle3Settings,
) -> Kle3Controller {
    let d = plant.dims().clone();
    let policy = lqr(plant, q_lqr, 1.0);
    let spec: Vec<(&str, f64, f64)> = domain.iter().map(|n| (*n, -1.0, 1.0)).collect();
    let dom = SearchDomain::new(&d, &spec).unwrap();
    Kle3Controller::new(
        Box::new(plant.clone()),
        Box::new(policy),
        Box::new(quad_cost(d.nx, d.nu, 0.5, 0.1, 1.0)),
        dom,
        &(Matrix::identity(spec.len(), spec.len()) * sigma),
        &(Matrix::identity(d.nu, d.nu) * r),
        settings,
    )
    .unwrap()
}

/// Importance: a two-bump mixture over the first domain coordinate(s).
pub fn bimodal(s: &[Vector], out: &mut [f64]) {
    for (o, si) in out.iter_mut().zip(s) {
        let mut a = 0.0;
        let mut b = 0.0;
        for i in 0..si.len() {
            a += (si[i] - 0.5).powi(2);
            b += (si[i] + 0.5).powi(2);
        }
        *o = (-a / 0.05).exp() + (-b / 0.05).exp();
    }
}
