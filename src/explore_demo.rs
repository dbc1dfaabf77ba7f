//! `kle3 explore`: KL-E3 on a planar point robot (double integrator, |a| ≤ 4 m/s²) held at the
//! origin by LQR, covering a two-bump target over its position, against LQR alone on the same
//! start. Writes the trajectory and a summary; prints how close the visited-position histogram
//! came to the target.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use kle3_core::explore::{Kle3Controller, Kle3Settings, Mode, SearchDomain};
use kle3_core::linalg::diag;
use kle3_core::{
    Bounds, Dims, EquilibriumPolicy, Integrator, IntegratorWorkspace, LinearPlant, LqrPolicy,
    Matrix, Plant, QuadraticCost, Vector,
};
use serde_json::json;

/// The target importance: bumps at (0.5, 0.5) and (−0.5, −0.5), variance 0.025 per axis.
pub fn bimodal(s: &[Vector], out: &mut [f64]) {
    for (o, si) in out.iter_mut().zip(s) {
        let a = (si[0] - 0.5).powi(2) + (si[1] - 0.5).powi(2);
        let b = (si[0] + 0.5).powi(2) + (si[1] + 0.5).powi(2);
        *o = (-a / 0.05).exp() + (-b / 0.05).exp();
    }
}

const BINS: usize = 10;

/// KL(p ‖ visited) over a 10×10 grid of [−1, 1]² (1e-3 floor per cell) \[nats\].
pub fn histogram_kl(visits: &[(f64, f64)]) -> f64 {
    let cell = |p: f64| {
        (((p + 1.0) / 2.0 * BINS as f64).floor() as isize).clamp(0, BINS as isize - 1) as usize
    };
    let mut h = vec![1e-3; BINS * BINS];
    for &(x, y) in visits {
        h[cell(x) * BINS + cell(y)] += 1.0;
    }
    let total: f64 = h.iter().sum();
    let mut p = vec![0.0; BINS * BINS];
    for i in 0..BINS {
        for j in 0..BINS {
            let c = |k: usize| -1.0 + (k as f64 + 0.5) * 2.0 / BINS as f64;
            let mut o = [0.0];
            bimodal(&[Vector::from_vec(vec![c(i), c(j)])], &mut o);
            p[i * BINS + j] = o[0] + 1e-3;
        }
    }
    let ptot: f64 = p.iter().sum();
    p.iter()
        .zip(&h)
        .map(|(pi, hi)| (pi / ptot) * ((pi / ptot) / (hi / total)).ln())
        .sum()
}

/// What one run measured.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// KL(p ‖ visited-position histogram) \[nats\].
    pub kl: f64,
    /// Exploration windows planned.
    pub windows: usize,
    /// Largest certified βλ.
    pub max_bound: f64,
    /// Steps spent within 0.25 m of each bump.
    pub near_modes: [usize; 2],
    /// Largest |x|, |y| reached \[m\].
    pub max_excursion: f64,
    /// Median planning-cycle time \[µs\].
    pub median_cycle_us: f64,
}

/// The most control cycles a run takes (its visits stay in memory, 16 bytes a cycle; 10⁷
/// cycles are 55 simulated hours).
pub const MAX_STEPS: usize = 10_000_000;

/// Runs KL-E3 (`explore`) or LQR alone for `steps` cycles of 0.02 s (1 to [`MAX_STEPS`]);
/// optionally writes CSV.
pub fn run(explore: bool, steps: usize, csv: Option<&Path>) -> Result<RunSummary, String> {
    if !(1..=MAX_STEPS).contains(&steps) {
        return Err(format!(
            "explore: steps = {steps}: expected 1 to {MAX_STEPS} control cycles"
        ));
    }
    let mut a = Matrix::zeros(4, 4);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    let b = Matrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
    let bounds = Bounds::symmetric(2, 4.0).map_err(|e| e.to_string())?;
    let plant = LinearPlant::new(a, b)
        .and_then(|p| {
            p.with_dims(Dims::named(["px", "py", "vx", "vy"], ["ax", "ay"]).second_order(2))
        })
        .and_then(|p| p.with_bounds(bounds))
        .map_err(|e| e.to_string())?;
    let policy = LqrPolicy::about(
        &plant,
        &Vector::zeros(4),
        &Vector::zeros(2),
        &(Matrix::identity(4, 4) * 10.0),
        &Matrix::identity(2, 2),
    )
    .map_err(|e| e.to_string())?;
    let cost = QuadraticCost::new(
        Matrix::identity(4, 4) * 0.5,
        Matrix::identity(2, 2) * 0.1,
        Matrix::identity(4, 4),
        Vector::zeros(4),
        Vector::zeros(2),
    )
    .map_err(|e| e.to_string())?;
    let domain = SearchDomain::new(plant.dims(), &[("px", -1.0, 1.0), ("py", -1.0, 1.0)])
        .map_err(|e| e.to_string())?;
    let settings = Kle3Settings {
        dt: 0.02,
        horizon: 0.6,
        memory: 2.0,
        samples: 100,
        kl_weight: 20.0,
        lambda0: 0.1,
        lambda_max: 0.1,
        seed: 3,
        ..Default::default()
    };
    let mut ctl = Kle3Controller::new(
        Box::new(plant.clone()),
        Box::new(policy.clone()),
        Box::new(cost),
        domain,
        &diag(&[0.02, 0.02]),
        &diag(&[0.05, 0.05]),
        settings,
    )
    .map_err(|e| e.to_string())?;
    let lyap = policy.lyapunov().expect("LQR has one");
    let mut w = match csv {
        Some(path) => {
            if let Some(d) = path.parent() {
                std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
            }
            // Renamed onto `path` at the end: a failed write leaves no half trajectory.
            let mut w = crate::experiment::outputs::AtomicFile::create(path)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            writeln!(w, "t,px,py,vx,vy,ax,ay,V,mode,MIG,tau,lambda,beta,bound")
                .map_err(|e| format!("{}: {e}", path.display()))?;
            Some(w)
        }
        None => None,
    };
    let mut ws = IntegratorWorkspace::new(4);
    let (mut x, mut next, mut u) = (
        Vector::from_vec(vec![0.05, -0.05, 0.0, 0.0]),
        Vector::zeros(4),
        Vector::zeros(2),
    );
    let mut visits = Vec::with_capacity(steps);
    let (mut windows, mut max_bound, mut near, mut exc) = (0usize, 0.0f64, [0usize; 2], 0.0f64);
    let mut cycle_us = Vec::new();
    for i in 0..steps {
        let t = i as f64 * 0.02;
        let (mode, mig, tau, lambda, beta, bound) = if explore {
            let start = Instant::now();
            let d = ctl
                .step(t, &x, &mut bimodal, &mut u)
                .map_err(|e| e.to_string())?;
            if d.planned {
                cycle_us.push(start.elapsed().as_secs_f64() * 1e6);
            }
            if d.planned && d.lambda > 0.0 {
                windows += 1;
                max_bound = max_bound.max(d.bound);
            }
            (d.mode, d.mig_tau, d.tau, d.lambda, d.beta, d.bound)
        } else {
            policy.control(&x, &mut u);
            (Mode::Equilibrium, 0.0, f64::NAN, 0.0, 0.0, 0.0)
        };
        if let Some(w) = w.as_mut() {
            writeln!(
                w,
                "{t:.2},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e},{},{mig:.6e},{tau:.4},{lambda:.4},{beta:.6e},{bound:.6e}",
                x[0],
                x[1],
                x[2],
                x[3],
                u[0],
                u[1],
                lyap.value(&x),
                mode.as_str()
            )
            .map_err(|e| format!("{}: {e}", w.path().display()))?;
        }
        visits.push((x[0], x[1]));
        near[0] += usize::from((x[0] - 0.5).hypot(x[1] - 0.5) < 0.25);
        near[1] += usize::from((x[0] + 0.5).hypot(x[1] + 0.5) < 0.25);
        exc = exc.max(x[0].abs()).max(x[1].abs());
        Integrator::Rk4.step(&plant, &x, &u, 0.02, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    if let Some(w) = w {
        let path = w.path().display().to_string();
        w.finish().map_err(|e| format!("{path}: {e}"))?;
    }
    cycle_us.sort_by(f64::total_cmp);
    Ok(RunSummary {
        kl: histogram_kl(&visits),
        windows,
        max_bound,
        near_modes: near,
        max_excursion: exc,
        median_cycle_us: cycle_us.get(cycle_us.len() / 2).copied().unwrap_or(0.0),
    })
}

/// Both runs; writes `kle3.csv`, `lqr.csv` and `summary.json` into `out`. Returns the text report.
pub fn compare(steps: usize, out: &Path) -> Result<String, String> {
    let kle3 = run(true, steps, Some(&out.join("kle3.csv")))?;
    let lqr = run(false, steps, Some(&out.join("lqr.csv")))?;
    let summary = json!({
        "steps": steps, "dt": 0.02,
        "kle3": {"kl_visits": kle3.kl, "windows": kle3.windows, "max_bound": kle3.max_bound, "near_modes": kle3.near_modes,
                 "max_excursion": kle3.max_excursion, "median_cycle_us": kle3.median_cycle_us},
        "lqr": {"kl_visits": lqr.kl, "near_modes": lqr.near_modes, "max_excursion": lqr.max_excursion},
    });
    let path = out.join("summary.json");
    crate::experiment::outputs::write_atomic(
        &path,
        serde_json::to_string_pretty(&summary)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    )?;
    Ok(format!(
        "planar point robot, LQR to the origin, target = two bumps at ±(0.5, 0.5); {steps} cycles of 0.02 s\n\
         \x20 KL(target ‖ visited positions)   KL-E3 {:.3} nats   LQR alone {:.3} nats\n\
         \x20 steps near the two bumps          KL-E3 {:?}   LQR alone {:?}\n\
         \x20 exploration windows {} (largest certified V rise βλ = {:.3e}); largest excursion {:.2} m\n\
         \x20 median planning cycle {:.1} µs\n\
         \x20 written: {}",
        kle3.kl,
        lqr.kl,
        kle3.near_modes,
        lqr.near_modes,
        kle3.windows,
        kle3.max_bound,
        kle3.max_excursion,
        kle3.median_cycle_us,
        out.display()
    ))
}
