//! A URDF robot as a [`Plant`]: x = (q, q̇), u = actuator commands, τ = B u − b∘q̇ − k∘q,
//! q̈ = ABA(q, q̇, τ). Jacobians ∂q̈/∂q, ∂q̈/∂q̇ exact (dual-number RNEA derivatives and M⁻¹);
//! ∂f/∂u = [0; M⁻¹B].

use std::path::Path;
use std::sync::Mutex;

use kle3_core::{Bounds, Dims, Integrator, IntegratorWorkspace, Matrix, Plant, Vector};
use nalgebra::DMatrix;
use nalgebra::RealField;
use num_dual::Dual64;

use crate::spatial::c;

use crate::aba::aba;
use crate::config::{ConfigError, RobotConfig};
use crate::contact::{add_contact_derivatives, contact_forces, ContactParams, ContactPoint};
use crate::crba::crba;
use crate::data::Data;
use crate::kinematics::update_transforms;
use crate::model::Model;
use crate::rnea::rnea;
use crate::rnea_derivatives::{aba_derivatives, rnea_derivatives, RneaDerivativesData};
use crate::spd::{ltl_factor, ltl_solve_rows};
use crate::urdf::UrdfError;
use crate::workspace_pool::WorkspacePool;

/// Why a robot could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The URDF was refused.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The config was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// A rigid-body tree driven by actuators at some joints.
#[derive(Debug)]
pub struct RigidBodyPlant {
    model: Model,
    dims: Dims,
    bounds: Bounds,
    /// B (n×nu): τ = B u.
    b: Matrix,
    /// Two copies: the planner's line-search threads evaluate the dynamics at once.
    data: WorkspacePool<Data<f64>>,
    /// Dual-number workspace and the seeded (q, q̇, q̈) and contact forces of the contact path
    /// (two copies, as `data`: the planner's adjoint evaluates Jacobians on two threads).
    dual: WorkspacePool<(Data<Dual64>, DualScratch)>,
    /// Workspace of the analytical RNEA derivatives (two copies).
    deriv: WorkspacePool<RneaDerivativesData>,
    /// Each body's parent (the tree for M's sparse factorisation).
    parents: Vec<Option<usize>>,
    /// Contact Jacobians by dual numbers instead of analytically (the tests' oracle).
    dual_contact_derivatives: bool,
    contacts: Vec<ContactPoint>,
    contact: ContactParams,
    ws: Mutex<IntegratorWorkspace>,
    /// Scratch of [`Plant::jacobians`] and of the contact forces in [`Plant::dynamics`], so that
    /// neither allocates after construction (two copies).
    scratch: WorkspacePool<JacobianScratch>,
    contact_forces: WorkspacePool<Vec<nalgebra::Vector6<f64>>>,
}

/// Seeded dual-number arguments of the contact path's RNEA derivatives (n each).
#[derive(Debug, Clone)]
struct DualScratch {
    q: Vec<Dual64>,
    v: Vec<Dual64>,
    a: Vec<Dual64>,
    fe: Vec<nalgebra::Vector6<Dual64>>,
}

/// Preallocated matrices of one Jacobian evaluation.
#[derive(Debug, Clone)]
struct JacobianScratch {
    /// ẋ at the linearisation point (2n).
    xdot: Vector,
    /// τ(q, q̇, u) (n).
    tau: Vec<f64>,
    /// ∂τ_c/∂q, ∂τ_c/∂q̇ of the contact torques (n×n each).
    cq: DMatrix<f64>,
    cv: DMatrix<f64>,
    /// −[∂τ/∂q + diag k, ∂τ/∂q̇ + diag b], then M⁻¹ times it (n×2n).
    rhs: DMatrix<f64>,
    /// The LᵀL factor of M (n², row-major), 1/L_ii (n) and the right-hand sides W of the
    /// solve (n × (2n + nu), row-major).
    l: Vec<f64>,
    inv_diag: Vec<f64>,
    w: Vec<f64>,
}

impl RigidBodyPlant {
    /// A plant from a model and actuation list (joint index, gear, u bounds).
    pub fn new(model: Model, actuation: &[(usize, f64, [f64; 2])]) -> Self {
        let n = model.nq();
        let nu = actuation.len();
        let mut b = Matrix::zeros(n, nu);
        for (k, (i, gear, _)) in actuation.iter().enumerate() {
            b[(*i, k)] = *gear;
        }
        let names = model.joint_names();
        let states: Vec<String> = names
            .iter()
            .cloned()
            .chain(names.iter().map(|n| format!("{n}_dot")))
            .collect();
        // `<joint>_effort` (the URDF's word for a joint's force or torque): a control must not
        // share its name with the joint's position state.
        let controls: Vec<String> = actuation
            .iter()
            .map(|(i, _, _)| format!("{}_effort", names[*i]))
            .collect();
        let revolute: Vec<bool> = model
            .bodies
            .iter()
            .map(|b| matches!(b.kind, crate::model::JointKind::Revolute(_)))
            .collect();
        let units = revolute
            .iter()
            .map(|&r| if r { "rad" } else { "m" })
            .chain(revolute.iter().map(|&r| if r { "rad/s" } else { "m/s" }));
        let control_units = actuation
            .iter()
            .map(|(i, _, _)| if revolute[*i] { "N·m" } else { "N" });
        let dims = Dims::named(states, controls)
            .second_order(n)
            .with_units(units, control_units);
        let bounds = Bounds::new(
            Vector::from_iterator(nu, actuation.iter().map(|a| a.2[0])),
            Vector::from_iterator(nu, actuation.iter().map(|a| a.2[1])),
        )
        .expect("bounds checked by the config");
        Self {
            data: WorkspacePool::new(Data::new(&model)),
            dual: WorkspacePool::new((
                Data::new(&model),
                DualScratch {
                    q: vec![Dual64::from(0.0); n],
                    v: vec![Dual64::from(0.0); n],
                    a: vec![Dual64::from(0.0); n],
                    fe: vec![nalgebra::Vector6::zeros(); n],
                },
            )),
            deriv: WorkspacePool::new(RneaDerivativesData::new(&model)),
            parents: model.bodies.iter().map(|b| b.parent).collect(),
            dual_contact_derivatives: false,
            contacts: Vec::new(),
            contact: ContactParams::default(),
            ws: Mutex::new(IntegratorWorkspace::new(2 * n)),
            scratch: WorkspacePool::new(JacobianScratch {
                xdot: Vector::zeros(2 * n),
                tau: vec![0.0; n],
                cq: DMatrix::zeros(n, n),
                cv: DMatrix::zeros(n, n),
                rhs: DMatrix::zeros(n, 2 * n),
                l: vec![0.0; n * n],
                inv_diag: vec![0.0; n],
                w: vec![0.0; n * (2 * n + nu)],
            }),
            contact_forces: WorkspacePool::new(vec![nalgebra::Vector6::zeros(); n]),
            model,
            dims,
            bounds,
            b,
        }
    }

    /// Adds soft ground contact at these points (see [`crate::contact`]).
    pub fn with_contacts(mut self, points: Vec<ContactPoint>, params: ContactParams) -> Self {
        self.contacts = points;
        self.contact = params;
        self
    }

    /// Loads a URDF and, optionally, its robot config (actuators, armature, stiffness, contacts).
    /// Without a config, no joint is actuated.
    pub fn from_files(urdf: &Path, config: Option<&Path>) -> Result<Self, RobotError> {
        Self::from_files_with_warnings(urdf, config).map(|(p, _)| p)
    }

    /// As [`Self::from_files`], with what was noticed while loading (inconsistent inertias,
    /// each naming its link).
    pub fn from_files_with_warnings(
        urdf: &Path,
        config: Option<&Path>,
    ) -> Result<(Self, Vec<String>), RobotError> {
        let shown = urdf.display().to_string();
        let text = crate::urdf_text::read_urdf_text(urdf)?;
        let Some(c) = config else {
            let l = crate::urdf::parse_urdf_with(&text, &shown, &Default::default())?;
            return Ok((Self::new(l.model, &[]), l.warnings));
        };
        let file = c.display().to_string();
        let cfg = RobotConfig::load(c)?;
        let opts = cfg.load_options(&file)?;
        let loaded = crate::urdf::parse_urdf_with(&text, &shown, &opts)?;
        let mut model = loaded.model;
        let actuation = cfg.apply(&mut model, &file)?;
        let (points, params) = cfg.contact_points(&model, &file)?;
        Ok((
            Self::new(model, &actuation).with_contacts(points, params),
            loaded.warnings,
        ))
    }

    /// The contact points.
    pub fn contacts(&self) -> &[ContactPoint] {
        &self.contacts
    }

    /// External contact forces at (q, q̇) in scalar T into `f_ext` (zeros without contacts).
    fn external<T: RealField + Copy>(
        &self,
        d: &mut Data<T>,
        q: &[T],
        v: &[T],
        f_ext: &mut [nalgebra::Vector6<T>],
    ) {
        if self.contacts.is_empty() {
            return;
        }
        update_transforms(&self.model, d, q);
        contact_forces(&self.model, d, v, &self.contacts, &self.contact, f_ext);
    }

    /// −[∂τ/∂q, ∂τ/∂q̇] of RNEA with the contact forces, by dual numbers (one pass per
    /// direction), into `rhs` (n × 2n).
    fn dual_rnea_derivatives(&self, q: &[f64], v: &[f64], qdd: &[f64], rhs: &mut DMatrix<f64>) {
        let n = self.model.nq();
        let mut guard = self.dual.lock();
        let (dd, ds) = &mut *guard;
        for (d, &x) in ds.q.iter_mut().zip(q) {
            *d = Dual64::from(x);
        }
        for (d, &x) in ds.v.iter_mut().zip(v) {
            *d = Dual64::from(x);
        }
        for (d, &x) in ds.a.iter_mut().zip(qdd) {
            *d = Dual64::from(x);
        }
        for j in 0..2 * n {
            if j < n {
                ds.q[j].eps = 1.0;
            } else {
                ds.v[j - n].eps = 1.0;
            }
            self.external(dd, &ds.q, &ds.v, &mut ds.fe);
            let fe = (!self.contacts.is_empty()).then_some(&ds.fe[..]);
            rnea(&self.model, dd, &ds.q, &ds.v, &ds.a, fe);
            for i in 0..n {
                rhs[(i, j)] = -dd.out[i].eps;
            }
            if j < n {
                ds.q[j].eps = 0.0;
            } else {
                ds.v[j - n].eps = 0.0;
            }
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The actuation matrix B (n×nu).
    pub fn actuation(&self) -> &Matrix {
        &self.b
    }

    /// τ = B u − b∘q̇ − k∘q.
    fn tau<T: RealField + Copy>(&self, q: &[T], v: &[T], u: &Vector, out: &mut [T]) {
        for i in 0..self.model.nq() {
            let bi = &self.model.bodies[i];
            let mut t = 0.0;
            for k in 0..u.len() {
                t += self.b[(i, k)] * u[k];
            }
            out[i] = c::<T>(t) - v[i] * c(bi.damping) - q[i] * c(bi.stiffness);
        }
    }

    /// M(q) (n×n) by CRBA.
    pub fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let mut d = self.data.lock();
        crba(&self.model, &mut d, q);
        d.m.clone()
    }
}

impl Plant for RigidBodyPlant {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    /// The URDF's finite joint position limits (continuous and unlimited joints have none).
    fn state_limits(&self) -> Vec<(usize, f64, f64)> {
        self.model
            .bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| {
                let l = &b.limits;
                l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper
            })
            .map(|(i, b)| (i, b.limits.lower, b.limits.upper))
            .collect()
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let n = self.model.nq();
        let (q, v) = (&x.as_slice()[..n], &x.as_slice()[n..]);
        let mut tau = [0.0f64; 64];
        let tau = &mut tau[..n.min(64)];
        let mut heap;
        let tau: &mut [f64] = if n <= 64 {
            tau
        } else {
            heap = vec![0.0; n];
            &mut heap
        };
        self.tau(q, v, u, tau);
        let mut d = self.data.lock();
        if self.contacts.is_empty() {
            aba(&self.model, &mut d, q, v, tau, None);
        } else {
            let mut fe = self.contact_forces.lock();
            self.external(&mut d, q, v, &mut fe);
            aba(&self.model, &mut d, q, v, tau, Some(&fe));
        }
        for i in 0..n {
            xdot[i] = v[i];
            xdot[n + i] = d.out[i];
        }
    }
    /// `contact.substeps` when there are contacts (stiff penalty forces), else 1.
    fn substeps(&self) -> usize {
        if self.contacts.is_empty() {
            1
        } else {
            self.contact.substeps
        }
    }
    /// [`Plant::substeps`] RK4 steps of dt/substeps.
    fn step(&self, x: &Vector, u: &Vector, dt: f64, next: &mut Vector) {
        let mut ws = self.ws.lock().unwrap_or_else(|e| e.into_inner());
        Integrator::Rk4.step_n(self, x, u, dt, self.substeps(), &mut ws, next);
    }

    /// Exact Jacobians by differentiating inverse dynamics: with q̈ = f(q, q̇, τ(q, q̇, u)) and
    /// τ = RNEA(q, q̇, q̈) − τ_passive, ∂q̈/∂(q, q̇) = −M⁻¹ [∂RNEA/∂(q, q̇) + (diag k, diag b)] at
    /// that q̈; ∂f/∂u = [0; M⁻¹B]. Without contacts one sweep gives q̈, M, its sparse LᵀL factor
    /// and the analytical RNEA derivatives ([`crate::rnea_derivatives::aba_derivatives`]); with
    /// contacts q̈ comes from ABA, M from CRBA and the RNEA derivatives from dual numbers (one
    /// RNEA pass per direction), the contact forces being differentiated along.
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let mut guard = self.scratch.lock();
        let s = &mut *guard;
        if self.contacts.is_empty() {
            self.jacobians_at(x, Derivative::Control(u), s, fx, fu);
        } else {
            self.dynamics(x, u, &mut s.xdot);
            self.jacobians_at(x, Derivative::InScratch, s, fx, fu);
        }
    }

    /// As [`Plant::jacobians`], with q̈ taken from the given ẋ = f(x, u) instead of computing it.
    fn jacobians_with_derivative(
        &self,
        x: &Vector,
        _u: &Vector,
        xdot: &Vector,
        fx: &mut Matrix,
        fu: &mut Matrix,
    ) {
        let mut guard = self.scratch.lock();
        self.jacobians_at(x, Derivative::Given(xdot), &mut guard, fx, fu);
    }
}

/// Where [`RigidBodyPlant::jacobians_at`] takes q̈ from.
enum Derivative<'a> {
    /// Computed from the control u in the same sweep as the derivatives (no contacts).
    Control(&'a Vector),
    /// The given ẋ = f(x, u).
    Given(&'a Vector),
    /// Already in the scratch's `xdot`.
    InScratch,
}

impl RigidBodyPlant {
    /// The Jacobians at x, q̈ from `qdd_from`.
    fn jacobians_at(
        &self,
        x: &Vector,
        qdd_from: Derivative<'_>,
        s: &mut JacobianScratch,
        fx: &mut Matrix,
        fu: &mut Matrix,
    ) {
        let n = self.model.nq();
        let (q, v) = (&x.as_slice()[..n], &x.as_slice()[n..]);
        let JacobianScratch {
            xdot,
            rhs,
            l,
            inv_diag,
            w,
            tau,
            cq,
            cv,
            ..
        } = s;
        if let Derivative::Given(xd) = qdd_from {
            xdot.copy_from(xd);
        }
        let fail = |fx: &mut Matrix, fu: &mut Matrix| {
            fx.fill(f64::NAN);
            fu.fill(f64::NAN);
        };
        // W = [−(∂τ/∂q + diag k), −(∂τ/∂q̇ + diag b), B] row-major (n × (2n + nu)), solved for
        // M⁻¹W in one pass of row axpys with M's sparse LᵀL factor: ∂q̈/∂(q, q̇) and ∂q̈/∂u.
        let nu = self.b.ncols();
        let cols = 2 * n + nu;
        let w = &mut w[..n * cols];
        let fill_w =
            |w: &mut [f64], dq: &dyn Fn(usize, usize) -> f64, dv: &dyn Fn(usize, usize) -> f64| {
                for i in 0..n {
                    let row = &mut w[i * cols..(i + 1) * cols];
                    for j in 0..n {
                        row[j] = -dq(i, j);
                        row[n + j] = -dv(i, j);
                    }
                    row[i] -= self.model.bodies[i].stiffness;
                    row[n + i] -= self.model.bodies[i].damping;
                    for k in 0..nu {
                        row[2 * n + k] = self.b[(i, k)];
                    }
                }
            };
        if self.contacts.is_empty() {
            let mut d = self.data.lock();
            let mut ws = self.deriv.lock();
            let ok = match qdd_from {
                Derivative::Control(u) => {
                    self.tau(q, v, u, &mut tau[..]);
                    aba_derivatives(&self.model, &mut d, &mut ws, q, v, tau)
                }
                _ => {
                    rnea_derivatives(&self.model, &mut d, &mut ws, q, v, &xdot.as_slice()[n..]);
                    ws.factor_mass_matrix()
                }
            };
            if !ok {
                return fail(fx, fu);
            }
            fill_w(w, &|i, j| ws.dtau_dq[(i, j)], &|i, j| ws.dtau_dv[(i, j)]);
            let (fl, fd, parents) = ws.factor();
            ltl_solve_rows(fl, fd, parents, w, cols);
        } else if !self.dual_contact_derivatives {
            // Contacts, analytically: τ = RNEA(q, q̇, q̈) − τ_c(q, q̇), with τ_c = Σ J_cᵀ F_c.
            let mut d = self.data.lock();
            let mut ws = self.deriv.lock();
            rnea_derivatives(&self.model, &mut d, &mut ws, q, v, &xdot.as_slice()[n..]);
            cq.fill(0.0);
            cv.fill(0.0);
            add_contact_derivatives(
                &self.model,
                &d.x_world,
                ws.world_motions(),
                ws.world_velocities(),
                &self.contacts,
                &self.contact,
                cq,
                cv,
            );
            if !ws.factor_mass_matrix() {
                return fail(fx, fu);
            }
            fill_w(w, &|i, j| ws.dtau_dq[(i, j)] - cq[(i, j)], &|i, j| {
                ws.dtau_dv[(i, j)] - cv[(i, j)]
            });
            let (fl, fd, parents) = ws.factor();
            ltl_solve_rows(fl, fd, parents, w, cols);
        } else {
            let mut d = self.data.lock();
            crba(&self.model, &mut d, q);
            let ok = ltl_factor(&d.m, &self.parents, l, inv_diag);
            drop(d);
            if !ok {
                return fail(fx, fu);
            }
            // dual_rnea_derivatives writes −∂τ: undo the sign for fill_w's.
            self.dual_rnea_derivatives(q, v, &xdot.as_slice()[n..], rhs);
            fill_w(w, &|i, j| -rhs[(i, j)], &|i, j| -rhs[(i, n + j)]);
            ltl_solve_rows(l, inv_diag, &self.parents, w, cols);
        }
        fx.fill(0.0);
        fu.fill(0.0);
        for i in 0..n {
            fx[(i, n + i)] = 1.0;
            let row = &w[i * cols..(i + 1) * cols];
            for j in 0..2 * n {
                fx[(n + i, j)] = row[j];
            }
            for k in 0..nu {
                fu[(n + i, k)] = row[2 * n + k];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytical_contact_jacobians_equal_the_dual_number_ones() {
        let d = crate::urdf_dir();
        let plant = RigidBodyPlant::from_files(
            &d.join("half_cheetah.urdf"),
            Some(&d.join("half_cheetah.toml")),
        )
        .unwrap();
        let mut dual = RigidBodyPlant::from_files(
            &d.join("half_cheetah.urdf"),
            Some(&d.join("half_cheetah.toml")),
        )
        .unwrap();
        dual.dual_contact_derivatives = true;
        let mut in_contact = 0;
        for s in 0..40 {
            let t = s as f64;
            // Torso heights from deep in the ground to well above it, moving and sliding.
            let mut x = Vector::from_fn(18, |i, _| 0.4 * ((i as f64) * 1.7 + t).sin());
            x[1] = -0.3 + 0.02 * t;
            let u = Vector::from_fn(6, |i, _| 0.3 * ((i as f64) - t).cos());
            let (mut fx, mut fu) = (Matrix::zeros(18, 18), Matrix::zeros(18, 6));
            let (mut fx2, mut fu2) = (fx.clone(), fu.clone());
            plant.jacobians(&x, &u, &mut fx, &mut fu);
            dual.jacobians(&x, &u, &mut fx2, &mut fu2);
            let scale = fx2.amax().max(1.0);
            in_contact += usize::from(scale > 100.0);
            assert!(
                (&fx - &fx2).amax() < 1e-10 * scale,
                "state {s}: analytical vs dual f_x differ by {:e} (scale {scale:e})",
                (&fx - &fx2).amax()
            );
            assert!(
                (&fu - &fu2).amax() < 1e-10 * fu2.amax().max(1.0),
                "state {s}: f_u"
            );
        }
        assert!(in_contact > 10, "only {in_contact} states in stiff contact");
    }

    #[test]
    fn jacobians_and_dynamics_from_two_threads_at_once_give_the_one_thread_bits() {
        // The planner's workers evaluate one plant from two threads (the workspace copies of
        // `WorkspacePool`): each result must not depend on which copy served it or on what the
        // other thread does meanwhile. Contact-free (cart), analytical contacts and dual-number
        // contacts (half-cheetah), 300 states per thread, both threads at once.
        let d = crate::urdf_dir();
        let load = |name: &str| {
            RigidBodyPlant::from_files(
                &d.join(format!("{name}.urdf")),
                Some(&d.join(format!("{name}.toml"))),
            )
            .unwrap()
        };
        let mut dual = load("half_cheetah");
        dual.dual_contact_derivatives = true;
        for plant in [load("cart_double_pendulum"), load("half_cheetah"), dual] {
            let (nx, nu) = (plant.dims().nx, plant.dims().nu);
            let state = |s: usize| {
                let t = s as f64;
                let mut x = Vector::from_fn(nx, |i, _| 0.4 * ((i as f64) * 1.7 + t).sin());
                if nx == 18 {
                    x[1] = -0.3 + 0.002 * t;
                }
                (x, Vector::from_fn(nu, |i, _| 0.3 * ((i as f64) - t).cos()))
            };
            let eval = |s: usize| {
                let (x, u) = state(s);
                let (mut fx, mut fu, mut xdot) = (
                    Matrix::zeros(nx, nx),
                    Matrix::zeros(nx, nu),
                    Vector::zeros(nx),
                );
                plant.dynamics(&x, &u, &mut xdot);
                plant.jacobians_with_derivative(&x, &u, &xdot, &mut fx, &mut fu);
                let (mut fx2, mut fu2) = (fx.clone(), fu.clone());
                plant.jacobians(&x, &u, &mut fx2, &mut fu2);
                (xdot, fx, fu, fx2, fu2)
            };
            let serial: Vec<_> = (0..600).map(eval).collect();
            let (even, odd) = std::thread::scope(|sc| {
                let h = sc.spawn(|| (0..300).map(|i| eval(2 * i + 1)).collect::<Vec<_>>());
                let even: Vec<_> = (0..300).map(|i| eval(2 * i)).collect();
                (even, h.join().unwrap())
            });
            for (i, (e, o)) in even.iter().zip(&odd).enumerate() {
                // Bit for bit (NaN-free here; `==` on f64 would let 0.0 = -0.0 pass, the Debug
                // strings do not).
                assert_eq!(
                    format!("{e:?}"),
                    format!("{:?}", serial[2 * i]),
                    "state {}",
                    2 * i
                );
                assert_eq!(
                    format!("{o:?}"),
                    format!("{:?}", serial[2 * i + 1]),
                    "state {}",
                    2 * i + 1
                );
            }
        }
    }
}
