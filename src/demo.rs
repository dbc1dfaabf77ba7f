//! The shipped demo: the nonlinear cart double pendulum balanced by LQR from a perturbed start.
//!
//! World: [`CartDoublePendulum`] (closed form) integrated with RK4 at 500 Hz. Policy: continuous
//! LQR on its linearisation at upright with the paper's weights Q = diag(q_x, 50, 50, 50, 700, 700),
//! R = 0.01 — except that the cart-position weight q_x defaults to 1, not the paper's 0: with
//! q_x = 0 the free cart position is an unobserved mode at λ = 0 on the imaginary axis and the
//! Riccati equation has no stabilising solution (kle3 refuses it and says so).

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use kle3_core::linalg::diag;
use kle3_core::{
    EquilibriumPolicy, Integrator, IntegratorWorkspace, LqrError, LqrPolicy, Plant, Vector,
};
use kle3_robots::{CartDoublePendulum, CartDoublePendulumParams};

/// The most steps (duration / dt) the demo runs.
pub const MAX_STEPS: usize = 10_000_000;

/// Settings of the demo. Defaults give the shipped run.
#[derive(Debug, Clone)]
pub struct DemoSettings {
    /// Simulated duration \[s\]. Default 10.
    pub duration: f64,
    /// Control and integration step \[s\]. Default 0.002 (500 Hz).
    pub dt: f64,
    /// Initial link angles (θ₁, θ₂) from upright \[rad\]. Default (0.15, −0.1).
    pub initial_angles: [f64; 2],
    /// LQR weight on the cart position. Default 1.
    pub q_cart: f64,
}

impl Default for DemoSettings {
    fn default() -> Self {
        Self {
            duration: 10.0,
            dt: 0.002,
            initial_angles: [0.15, -0.1],
            q_cart: 1.0,
        }
    }
}

/// Why the demo could not run.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The LQR design failed.
    #[error("LQR design: {0}")]
    Lqr(#[from] LqrError),
    /// Writing the trajectory failed.
    #[error("writing {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A setting is out of range (NaN included).
    #[error("demo setting {field} = {value}: expected {expected}")]
    Setting {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
}

/// What the demo measured.
#[derive(Debug, Clone)]
pub struct DemoReport {
    /// Steps simulated.
    pub steps: usize,
    /// Largest |θ₁|, |θ₂| over the run \[rad\].
    pub max_angle: f64,
    /// |θ₁| + |θ₂| at the end \[rad\].
    pub final_angle: f64,
    /// V(x) at the start and at the end.
    pub v_start: f64,
    /// V(x) at the end.
    pub v_end: f64,
    /// Largest |u| applied \[N\].
    pub max_force: f64,
    /// Wall-clock time of the simulation loop \[s\].
    pub wall_seconds: f64,
    /// Closed-loop spectral abscissa of the linearised design [1/s].
    pub closed_loop_abscissa: f64,
}

impl DemoReport {
    /// Whether LQR held the pendulum: both links within [`Self::BALANCED_RAD`] of upright at
    /// the end and V lower than at the start. A start far from upright (`--theta1 100`) fell
    /// and swung, and the demo still said "balanced by LQR".
    pub fn balanced(&self) -> bool {
        self.final_angle < Self::BALANCED_RAD && self.v_end < self.v_start
    }

    /// The end angle |θ₁| + |θ₂| below which the pendulum counts as balanced \[rad\].
    pub const BALANCED_RAD: f64 = 0.05;
}

/// Runs the demo; when `csv` is given, writes `t,x…,u,V` per step to it.
pub fn run(settings: &DemoSettings, csv: Option<&Path>) -> Result<DemoReport, DemoError> {
    for (field, value) in [("duration", settings.duration), ("dt", settings.dt)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(DemoError::Setting {
                field,
                value,
                expected: "a finite value > 0",
            });
        }
    }
    let angles = settings.initial_angles;
    for (field, value) in [
        ("theta1", angles[0]),
        ("theta2", angles[1]),
        ("q_cart", settings.q_cart),
    ] {
        if !value.is_finite() {
            return Err(DemoError::Setting {
                field,
                value,
                expected: "a finite value",
            });
        }
    }
    // The trajectory is written as it runs (≈ 110 bytes a step), so memory is not the limit:
    // the file and the wall time are.
    let steps = settings.duration / settings.dt;
    if steps.round() > MAX_STEPS as f64 {
        return Err(DemoError::Setting {
            field: "duration",
            value: settings.duration,
            expected: "at most 10 000 000 steps of dt (20 000 s at 500 Hz; ≈ 1.1 GB of CSV)",
        });
    }
    let plant = CartDoublePendulum::new(CartDoublePendulumParams::default())
        .expect("default parameters are valid");
    let x_eq = Vector::zeros(6);
    let u_eq = Vector::zeros(1);
    let q = diag(&[settings.q_cart, 50.0, 50.0, 50.0, 700.0, 700.0]);
    let r = diag(&[0.01]);
    let policy = LqrPolicy::about(&plant, &x_eq, &u_eq, &q, &r)?;
    let lyap = policy.lyapunov().expect("LQR has a Lyapunov function");

    let mut writer = match csv {
        Some(path) => {
            let io = |source| DemoError::Io {
                path: path.display().to_string(),
                source,
            };
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(io)?;
            }
            // Renamed onto `path` at the end: a failed write leaves no half trajectory.
            let mut w = crate::experiment::outputs::AtomicFile::create(path).map_err(io)?;
            let d = plant.dims();
            let header: Vec<&str> = std::iter::once("t")
                .chain(d.state_names.iter().map(String::as_str))
                .chain(d.control_names.iter().map(String::as_str))
                .chain(std::iter::once("V"))
                .collect();
            writeln!(w, "{}", header.join(",")).map_err(io)?;
            Some((w, path))
        }
        None => None,
    };

    let steps = (settings.duration / settings.dt).round() as usize;
    let mut x = Vector::from_vec(vec![
        0.0,
        settings.initial_angles[0],
        settings.initial_angles[1],
        0.0,
        0.0,
        0.0,
    ]);
    let mut next = x.clone();
    let mut u = Vector::zeros(1);
    let mut ws = IntegratorWorkspace::new(6);
    let v_start = lyap.value(&x);
    let (mut max_angle, mut max_force) = (0.0f64, 0.0f64);
    let start = Instant::now();
    for i in 0..=steps {
        policy.control(&x, &mut u);
        max_angle = max_angle.max(x[1].abs()).max(x[2].abs());
        max_force = max_force.max(u[0].abs());
        if let Some((w, path)) = writer.as_mut() {
            let t = i as f64 * settings.dt;
            writeln!(
                w,
                "{t:.4},{},{},{}",
                x.iter()
                    .map(|v| format!("{v:.6e}"))
                    .collect::<Vec<_>>()
                    .join(","),
                format_args!("{:.6e}", u[0]),
                format_args!("{:.6e}", lyap.value(&x))
            )
            .map_err(|source| DemoError::Io {
                path: path.display().to_string(),
                source,
            })?;
        }
        if i == steps {
            break;
        }
        Integrator::Rk4.step(&plant, &x, &u, settings.dt, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    if let Some((w, path)) = writer {
        w.finish().map_err(|source| DemoError::Io {
            path: path.display().to_string(),
            source,
        })?;
    }
    Ok(DemoReport {
        steps,
        max_angle,
        final_angle: x[1].abs() + x[2].abs(),
        v_start,
        v_end: lyap.value(&x),
        max_force,
        wall_seconds,
        closed_loop_abscissa: policy.solution().closed_loop,
    })
}
