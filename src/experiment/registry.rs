//! Every built-in type of every role, each registered in exactly one line of one table here:
//! (name, parameters, builder). `kle3 list` prints these tables; the runner looks types up in them.

use kle3_core::gp::{Rbf, SparseGp};
use kle3_core::linalg::diag;
use kle3_core::{
    Bounds, Dims, EquilibriumPolicy, GaussianMixture, GpVariance, ImportanceMeasure, Learner,
    LinearIndependence, LinearPlant, Linearized, LqrPolicy, Matrix, Plant, QuadraticCost, TaskCost,
    UniformImportance, Vector,
};
use kle3_robots::{
    CartDoublePendulum, CartDoublePendulumParams, Quadrotor, QuadrotorLqr, RigidBodyPlant,
};
use serde::Deserialize;
use toml::Table;

use super::spec::{ConfigError, ExperimentFile};

/// A built plant and its default initial state.
pub type BuiltPlant = (Box<dyn Plant>, Vector);

/// Builds a plant from its parameters; `world` is the built world (for `linearized`).
pub type PlantBuilder =
    fn(&ExperimentFile, &str, &Table, Option<&dyn Plant>) -> Result<BuiltPlant, ConfigError>;
/// Builds a policy for the model.
pub type PolicyBuilder =
    fn(&ExperimentFile, &Table, &dyn Plant) -> Result<Box<dyn EquilibriumPolicy>, ConfigError>;
/// Builds a task cost for the model.
pub type TaskBuilder =
    fn(&ExperimentFile, &Table, &dyn Plant) -> Result<Box<dyn TaskCost>, ConfigError>;
/// Builds an importance measure.
pub type MeasureBuilder =
    fn(&ExperimentFile, &Table) -> Result<Box<dyn ImportanceMeasure>, ConfigError>;

/// World and model plants.
pub const PLANTS: &[(&str, &str, PlantBuilder)] = &[
    ("cart_double_pendulum", "closed-form cart double pendulum: cart_mass, link_masses, link_lengths, gravity, cart_damping, joint_damping, force_limit; initial_state", cart_double_pendulum),
    ("urdf", "a URDF robot: file, config (robot TOML beside it); initial_state", urdf),
    ("point_mass", "a double integrator: dims (1–3), accel_limit [m/s²]; initial_state", point_mass),
    ("quadrotor", "rigid body on SE(3) with thrusters: urdf, config; initial position", quadrotor),
    ("linearized", "(model only) the world linearised about x0 (default: the world's initial state) and u0 (default 0)", linearized),
];

/// Equilibrium policies.
pub const POLICIES: &[(&str, &str, PolicyBuilder)] = &[
    ("lqr", "continuous LQR on the model linearised at (x0, u0): q (diagonal, nx), r (diagonal, nu), x0, u0", lqr),
    ("quadrotor_lqr", "LQR on the quadrotor's 12-D hover linearisation: q (diagonal, 12), r (diagonal, nu), position", quadrotor_lqr),
];

/// Task costs.
pub const TASKS: &[(&str, &str, TaskBuilder)] = &[
    ("none", "no task cost (pure coverage)", task_none),
    ("quadratic", "½(x − x_ref)ᵀQ(x − x_ref) + ½uᵀRu, terminal ½(x − x_ref)ᵀQf(x − x_ref): q, r, qf (diagonals), x_ref", task_quadratic),
];

/// Importance measures.
pub const MEASURES: &[(&str, &str, MeasureBuilder)] = &[
    (
        "linear_independence",
        "δ(s) = k(s,s) − kᵀK⁻¹k from the learner",
        |_, _| Ok(Box::new(LinearIndependence)),
    ),
    (
        "gp_variance",
        "the learner's predictive variance",
        |_, _| Ok(Box::new(GpVariance)),
    ),
    ("uniform", "p̃ = 1", |_, _| Ok(Box::new(UniformImportance))),
    (
        "gaussian_mixture",
        "fixed target: weights, means, covariances (diagonals)",
        gaussian_mixture,
    ),
];

/// Builds a learner with `inputs` inputs and `outputs` outputs from its parameters (the
/// `[learner]` table without `type` and `inputs`, which the runner reads itself).
pub type LearnerBuilder =
    fn(&ExperimentFile, &Table, usize, usize) -> Result<Box<dyn Learner>, ConfigError>;

/// Learners. Every learner also takes `inputs` (names of x/u components: the learner's input z).
pub const LEARNERS: &[(&str, &str, LearnerBuilder)] = &[(
    "sparse_gp",
    "incremental sparse GP with an RBF-ARD kernel: inputs, lengthscales, signal_variance, noise_variance, budget, novelty_threshold (η: δ ≤ η·s² is not stored; default 0)",
    sparse_gp,
)];

/// Measurements (what the robot senses).
pub const MEASUREMENTS: &[(&str, &str)] = &[
    (
        "shape_height",
        "y = amplitude·sin(2π s/wavelength) + noise at state component `component`",
    ),
    (
        "state_derivative",
        "y = Δx/Δt of the state components `components`, + noise",
    ),
];

/// Baselines.
pub const BASELINES: &[(&str, &str)] = &[
    ("policy_only", "the equilibrium policy alone"),
    (
        "noise",
        "the policy plus uniform noise of ± fraction of the control range",
    ),
    (
        "matched_noise",
        "the policy plus uniform noise with the trial's KL-E3 mean |u| per control (match = \"effort\", re-run to 1 %) or mean |u − μ(x)| (match = \"perturbation\")",
    ),
];

/// (name, parameters) of the built-in types of a plugin-capable role — the role names of
/// [`kle3_core::plugin::ROLES`] — for `kle3 list` and the plugin loader's collision check.
pub fn builtin_types(role: &str) -> Vec<(&'static str, &'static str)> {
    fn rows<T>(t: &[(&'static str, &'static str, T)]) -> Vec<(&'static str, &'static str)> {
        t.iter().map(|e| (e.0, e.1)).collect()
    }
    match role {
        "plant" => rows(PLANTS),
        "measure" => rows(MEASURES),
        "policy" => rows(POLICIES),
        "task" => rows(TASKS),
        "learner" => rows(LEARNERS),
        _ => Vec::new(),
    }
}

/// Finds a registered type, or an error with the closest name and the list.
pub fn lookup<'a, T>(
    file: &ExperimentFile,
    section: &str,
    kind: &str,
    table: &'a [(&'static str, &'static str, T)],
) -> Result<&'a T, ConfigError> {
    table
        .iter()
        .find(|e| e.0 == kind)
        .map(|e| &e.2)
        .ok_or_else(|| unknown(file, section, kind, table.iter().map(|e| e.0)))
}

/// The "unknown type" error.
pub fn unknown<'a>(
    file: &ExperimentFile,
    section: &str,
    kind: &str,
    names: impl Iterator<Item = &'a str> + Clone,
) -> ConfigError {
    let hint = kle3_core::explore::closest(kind, names.clone())
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    file.error(
        section,
        format!(
            "[{section}] type = \"{kind}\": unknown type{hint}; expected one of {}",
            names.collect::<Vec<_>>().join(", ")
        ),
    )
}

fn check_len(
    file: &ExperimentFile,
    section: &str,
    field: &str,
    v: &[f64],
    n: usize,
) -> Result<(), ConfigError> {
    if v.len() != n {
        return Err(file.error(
            section,
            format!(
                "[{section}] {field}: {} numbers given, expected {n}",
                v.len()
            ),
        ));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(file.error(section, format!("[{section}] {field}: {x} is not finite")));
    }
    Ok(())
}

/// An optional vector field of length `n` (zeros when absent).
fn vector_or_zeros(
    file: &ExperimentFile,
    section: &str,
    field: &str,
    v: Option<Vec<f64>>,
    n: usize,
) -> Result<Vector, ConfigError> {
    match v {
        None => Ok(Vector::zeros(n)),
        Some(v) => {
            check_len(file, section, field, &v, n)?;
            Ok(Vector::from_vec(v))
        }
    }
}

/// The optional `initial_state` (zeros when absent; also checks it is finite).
pub(super) fn initial(
    file: &ExperimentFile,
    section: &str,
    v: Option<Vec<f64>>,
    n: usize,
) -> Result<Vector, ConfigError> {
    vector_or_zeros(file, section, "initial_state", v, n)
}

fn cart_double_pendulum(
    f: &ExperimentFile,
    s: &str,
    t: &Table,
    _: Option<&dyn Plant>,
) -> Result<BuiltPlant, ConfigError> {
    let mut t = t.clone();
    let x0 = match t.remove("initial_state") {
        None => None,
        Some(v) => Some(
            v.try_into::<Vec<f64>>()
                .map_err(|e| f.error(s, format!("[{s}] initial_state: {}", e.message())))?,
        ),
    };
    let p: CartDoublePendulumParams = f.params(s, "cart_double_pendulum", &t)?;
    let plant = CartDoublePendulum::new(p).map_err(|e| f.error(s, format!("[{s}] {e}")))?;
    Ok((Box::new(plant), initial(f, s, x0, 6)?))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfSpec {
    file: String,
    config: Option<String>,
    initial_state: Option<Vec<f64>>,
}

fn urdf(
    f: &ExperimentFile,
    s: &str,
    t: &Table,
    _: Option<&dyn Plant>,
) -> Result<BuiltPlant, ConfigError> {
    let p: UrdfSpec = f.params(s, "urdf", t)?;
    let config = p.config.as_ref().map(|c| f.resolve(c));
    let plant = RigidBodyPlant::from_files(&f.resolve(&p.file), config.as_deref())
        .map_err(|e| f.error(s, format!("[{s}] {e}")))?;
    let n = plant.dims().nx;
    Ok((Box::new(plant), initial(f, s, p.initial_state, n)?))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PointSpec {
    #[serde(default = "two")]
    dims: usize,
    accel_limit: f64,
    initial_state: Option<Vec<f64>>,
}

fn two() -> usize {
    2
}

fn point_mass(
    f: &ExperimentFile,
    s: &str,
    t: &Table,
    _: Option<&dyn Plant>,
) -> Result<BuiltPlant, ConfigError> {
    let p: PointSpec = f.params(s, "point_mass", t)?;
    if !(1..=3).contains(&p.dims) {
        return Err(f.error(s, format!("[{s}] dims = {}: expected 1, 2 or 3", p.dims)));
    }
    if !(p.accel_limit.is_finite() && p.accel_limit > 0.0) {
        return Err(f.error(
            s,
            format!(
                "[{s}] accel_limit = {}: expected a finite value > 0",
                p.accel_limit
            ),
        ));
    }
    let d = p.dims;
    let mut a = Matrix::zeros(2 * d, 2 * d);
    let mut b = Matrix::zeros(2 * d, d);
    for i in 0..d {
        a[(i, d + i)] = 1.0;
        b[(d + i, i)] = 1.0;
    }
    let axes = ["x", "y", "z"];
    let states: Vec<String> = (0..d)
        .map(|i| axes[i].to_string())
        .chain((0..d).map(|i| format!("{}_dot", axes[i])))
        .collect();
    let controls: Vec<String> = (0..d).map(|i| format!("a{}", axes[i])).collect();
    let plant = LinearPlant::new(a, b)
        .and_then(|pl| pl.with_dims(Dims::named(states, controls).second_order(d)))
        .and_then(|pl| pl.with_bounds(Bounds::symmetric(d, p.accel_limit).expect("checked")))
        .map_err(|e| f.error(s, format!("[{s}] {e}")))?;
    Ok((Box::new(plant), initial(f, s, p.initial_state, 2 * d)?))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QuadSpec {
    urdf: String,
    config: String,
    #[serde(default)]
    position: [f64; 3],
}

fn quadrotor(
    f: &ExperimentFile,
    s: &str,
    t: &Table,
    _: Option<&dyn Plant>,
) -> Result<BuiltPlant, ConfigError> {
    let p: QuadSpec = f.params(s, "quadrotor", t)?;
    let q = Quadrotor::from_files(&f.resolve(&p.urdf), &f.resolve(&p.config))
        .map_err(|e| f.error(s, format!("[{s}] {e}")))?;
    let x0 = Quadrotor::state(
        &nalgebra::Matrix3::identity(),
        &nalgebra::Vector3::from(p.position),
        &nalgebra::Vector3::zeros(),
        &nalgebra::Vector3::zeros(),
    );
    Ok((Box::new(q), x0))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LinSpec {
    x0: Option<Vec<f64>>,
    u0: Option<Vec<f64>>,
}

fn linearized(
    f: &ExperimentFile,
    s: &str,
    t: &Table,
    world: Option<&dyn Plant>,
) -> Result<BuiltPlant, ConfigError> {
    let p: LinSpec = f.params(s, "linearized", t)?;
    let w = world.ok_or_else(|| {
        f.error(
            s,
            format!(
                "[{s}] type \"linearized\" is only valid for [model] (it linearises the world)"
            ),
        )
    })?;
    let (nx, nu) = (w.dims().nx, w.dims().nu);
    let x0 = vector_or_zeros(f, s, "x0", p.x0, nx)?;
    let u0 = vector_or_zeros(f, s, "u0", p.u0, nu)?;
    let lin = Linearized::new(w, &x0, &u0).map_err(|e| f.error(s, format!("[{s}] {e}")))?;
    Ok((Box::new(lin), x0))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LqrSpec {
    q: Vec<f64>,
    r: Vec<f64>,
    x0: Option<Vec<f64>>,
    u0: Option<Vec<f64>>,
}

fn lqr(
    f: &ExperimentFile,
    t: &Table,
    model: &dyn Plant,
) -> Result<Box<dyn EquilibriumPolicy>, ConfigError> {
    let s = "policy";
    let p: LqrSpec = f.params(s, "lqr", t)?;
    let (nx, nu) = (model.dims().nx, model.dims().nu);
    check_len(f, s, "q", &p.q, nx)?;
    check_len(f, s, "r", &p.r, nu)?;
    let x0 = vector_or_zeros(f, s, "x0", p.x0, nx)?;
    let u0 = vector_or_zeros(f, s, "u0", p.u0, nu)?;
    let pol = LqrPolicy::about(model, &x0, &u0, &diag(&p.q), &diag(&p.r))
        .map_err(|e| f.error(s, format!("[policy] lqr: {e}")))?;
    Ok(Box::new(pol))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QuadLqrSpec {
    q: Vec<f64>,
    r: Vec<f64>,
    #[serde(default)]
    position: [f64; 3],
    urdf: String,
    config: String,
}

fn quadrotor_lqr(
    f: &ExperimentFile,
    t: &Table,
    _model: &dyn Plant,
) -> Result<Box<dyn EquilibriumPolicy>, ConfigError> {
    let s = "policy";
    let p: QuadLqrSpec = f.params(s, "quadrotor_lqr", t)?;
    let q = Quadrotor::from_files(&f.resolve(&p.urdf), &f.resolve(&p.config))
        .map_err(|e| f.error(s, format!("[{s}] {e}")))?;
    check_len(f, s, "q", &p.q, 12)?;
    check_len(f, s, "r", &p.r, q.dims().nu)?;
    let pol = QuadrotorLqr::hover(
        &q,
        nalgebra::Vector3::from(p.position),
        &diag(&p.q),
        &diag(&p.r),
    )
    .map_err(|e| f.error(s, format!("[policy] {e}")))?;
    Ok(Box::new(pol))
}

fn task_none(
    _: &ExperimentFile,
    _: &Table,
    m: &dyn Plant,
) -> Result<Box<dyn TaskCost>, ConfigError> {
    let (nx, nu) = (m.dims().nx, m.dims().nu);
    Ok(Box::new(
        QuadraticCost::new(
            Matrix::zeros(nx, nx),
            Matrix::zeros(nu, nu),
            Matrix::zeros(nx, nx),
            Vector::zeros(nx),
            Vector::zeros(nu),
        )
        .expect("zeros"),
    ))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QuadraticSpec {
    q: Vec<f64>,
    #[serde(default)]
    r: Option<Vec<f64>>,
    #[serde(default)]
    qf: Option<Vec<f64>>,
    #[serde(default)]
    x_ref: Option<Vec<f64>>,
}

fn task_quadratic(
    f: &ExperimentFile,
    t: &Table,
    m: &dyn Plant,
) -> Result<Box<dyn TaskCost>, ConfigError> {
    let s = "task";
    let p: QuadraticSpec = f.params(s, "quadratic", t)?;
    let (nx, nu) = (m.dims().nx, m.dims().nu);
    check_len(f, s, "q", &p.q, nx)?;
    let r = p.r.unwrap_or_else(|| vec![0.0; nu]);
    check_len(f, s, "r", &r, nu)?;
    let qf = p.qf.unwrap_or_else(|| vec![0.0; nx]);
    check_len(f, s, "qf", &qf, nx)?;
    let x_ref = vector_or_zeros(f, s, "x_ref", p.x_ref, nx)?;
    QuadraticCost::new(diag(&p.q), diag(&r), diag(&qf), x_ref, Vector::zeros(nu))
        .map(|c| Box::new(c) as Box<dyn TaskCost>)
        .map_err(|e| f.error(s, format!("[task] quadratic: {e}")))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MixtureSpec {
    weights: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Vec<f64>>,
}

fn gaussian_mixture(
    f: &ExperimentFile,
    t: &Table,
) -> Result<Box<dyn ImportanceMeasure>, ConfigError> {
    let p: MixtureSpec = f.params("measure", "gaussian_mixture", t)?;
    let m = GaussianMixture::new(
        p.weights,
        p.means.into_iter().map(Vector::from_vec).collect(),
        p.covariances.iter().map(|c| diag(c)).collect(),
    )
    .map_err(|e| f.error("measure", format!("[measure] {e}")))?;
    Ok(Box::new(m))
}

/// Parameters of the `sparse_gp` learner.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SparseGpSpec {
    /// RBF lengthscales (one per input, or one for all).
    lengthscales: Vec<f64>,
    /// Signal variance s².
    signal_variance: f64,
    /// Noise variance σ².
    noise_variance: f64,
    /// Budget M.
    budget: usize,
    /// η: observations with δ(z) ≤ η·s² are not stored. Default 0.
    #[serde(default)]
    novelty_threshold: f64,
}

fn sparse_gp(
    f: &ExperimentFile,
    t: &Table,
    d: usize,
    outputs: usize,
) -> Result<Box<dyn Learner>, ConfigError> {
    let p: SparseGpSpec = f.params("learner", "sparse_gp", t)?;
    let ls = if p.lengthscales.len() == 1 {
        vec![p.lengthscales[0]; d]
    } else {
        p.lengthscales.clone()
    };
    check_len(f, "learner", "lengthscales", &ls, d)?;
    let k = Rbf::new(Vector::from_vec(ls), p.signal_variance)
        .map_err(|e| f.error("learner", format!("[learner] {e}")))?;
    let gp = SparseGp::new(k, p.noise_variance, p.budget, outputs)
        .and_then(|g| g.with_novelty_threshold(p.novelty_threshold))
        .map_err(|e| f.error("learner", format!("[learner] {e}")))?;
    Ok(Box::new(gp))
}
