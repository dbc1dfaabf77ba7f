//! The data and results of one planning cycle of a linear-model experiment, as JSON, for the
//! NumPy and JAX implementations of the same cycle in `tools/bench/` (which check that they
//! reproduce kle3's numbers before timing themselves).
//!
//! Covered: a linear planning model (its exact step x⁺ = Φ_x x + Φ_u u + φ₀), a policy affine
//! in x up to saturation (μ(x) = clamp(c − K x)), a quadratic Lyapunov function
//! V(x) = (x − x₀)ᵀP(x − x₀), no task cost, no barrier, a search domain of states, diagonal R.

use kle3_core::explore::{Component, Kle3Controller, WindowControl};
use kle3_core::{Matrix, Vector};
use serde_json::{json, Value};

fn mat(m: &Matrix) -> Value {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<_>>())
        .collect::<Vec<_>>()
        .into()
}

fn vecs(v: &[Vector]) -> Value {
    v.iter()
        .map(|x| x.iter().copied().collect::<Vec<_>>())
        .collect::<Vec<_>>()
        .into()
}

fn vec1(v: &Vector) -> Value {
    v.iter().copied().collect::<Vec<_>>().into()
}

/// The last planning cycle of `c`, planned from `x0`: its inputs (the model's step, the policy's
/// gain, V's matrix, samples, p, memory, settings) and kle3's results (J(0), D_KL, τ's step,
/// MIG(τ), δμ⋆(τ), λ, J(λ), trials). Err: why the experiment is outside what the NumPy/JAX
/// cycles implement.
pub fn linear_cycle(c: &Kle3Controller, x0: &Vector) -> Result<Value, String> {
    let s = c.settings();
    let (phi_x, phi_u, phi_0, h_u) = c
        .linear_planning_step()
        .ok_or("the planning model is not linear")?;
    let (nx, nu) = (phi_x.nrows(), phi_u.ncols());
    let policy = c.policy();
    let lyap = policy
        .lyapunov()
        .ok_or("the policy has no Lyapunov function")?;
    // P from the gradient ∇V = 2P(x − x_c) of a quadratic; x_c from ∇V(x0) = 2P(x0 − x_c).
    let mut g0 = Vector::zeros(nx);
    lyap.gradient(x0, &mut g0);
    let mut p = Matrix::zeros(nx, nx);
    let mut g = Vector::zeros(nx);
    for j in 0..nx {
        let mut x = x0.clone();
        x[j] += 1.0;
        lyap.gradient(&x, &mut g);
        p.set_column(j, &(0.5 * (&g - &g0)));
    }
    let centre = x0
        - p.clone()
            .lu()
            .solve(&(0.5 * &g0))
            .ok_or("the Lyapunov function's Hessian is singular (V has free directions; the peers need V(x) = (x − x_c)ᵀP(x − x_c) with P invertible)")?;
    for t in 0..5 {
        let x = Vector::from_fn(nx, |i, _| {
            x0[i] + 0.1 * (((t * 5 + i * 3) % 7) as f64 - 3.0)
        });
        let d = &x - &centre;
        let v = d.dot(&(&p * &d));
        if (v - lyap.value(&x)).abs() > 1e-9 * (1.0 + v.abs()) {
            return Err("the Lyapunov function is not quadratic".into());
        }
    }
    // K = −μ_x at V's centre, the equilibrium, where μ is not saturated (rows from the
    // transpose product with unit vectors); c = μ(x_c) + K x_c.
    let mut k = Matrix::zeros(nu, nx);
    let mut scratch = Matrix::zeros(nu, nx);
    for i in 0..nu {
        let mut e = Vector::zeros(nu);
        e[i] = 1.0;
        let mut row = Vector::zeros(nx);
        policy.add_jacobian_transpose_product(&centre, &e, &mut scratch, &mut row);
        for j in 0..nx {
            k[(i, j)] = -row[j];
        }
    }
    let mut mu_c = Vector::zeros(nu);
    policy.control(&centre, &mut mu_c);
    let offset = &mu_c + &k * &centre;
    let mut mu0 = Vector::zeros(nu);
    policy.control(x0, &mut mu0);
    // The policy must be that affine map wherever it is unsaturated: checked at random states.
    let bounds = c.model().control_bounds();
    let mut probe = Vector::zeros(nu);
    for t in 0..40 {
        let base = if t % 2 == 0 { x0 } else { &centre };
        let x = Vector::from_fn(nx, |i, _| {
            base[i] + 1e-3 * (((t * 7 + i * 13) % 11) as f64 - 5.0)
        });
        policy.control(&x, &mut probe);
        let mut affine = &offset - &k * &x;
        bounds.clamp(&mut affine);
        if (&probe - &affine).amax() > 1e-9 * (1.0 + probe.amax()) {
            return Err("the policy is not affine up to saturation".into());
        }
    }
    let z = (Vector::zeros(nx), Vector::zeros(nu));
    let cost = c.cost();
    if cost.running(x0, &mu0) != 0.0 || cost.running(&z.0, &z.1) != 0.0 || cost.terminal(x0) != 0.0
    {
        return Err("the experiment has a task cost ([task])".into());
    }
    if s.barrier_weight != 0.0 {
        return Err("the experiment has a barrier (barrier_weight > 0)".into());
    }
    let domain = c.domain();
    let idx: Vec<usize> = domain
        .components()
        .iter()
        .map(|c| match *c {
            Component::State(i) => Ok(i),
            Component::Control(_) => Err("the search domain has a control component".to_string()),
        })
        .collect::<Result<_, _>>()?;
    let r = c.r();
    if (0..nu).any(|i| (0..nu).any(|j| i != j && r[(i, j)] != 0.0)) {
        return Err("R is not diagonal".into());
    }
    let cov = c.coverage();
    let l_inv = cov.whitening();
    let samples_w: Vec<Vector> = cov.samples().iter().map(|x| l_inv * x).collect();
    let d = c.diagnostics();
    let dt = s.dt;
    let model = json!({
        "nx": nx, "nu": nu, "d": idx.len(), "h": c.horizon_steps(), "dt": dt,
        "n_samples": cov.n_samples(), "memory_points": cov.memory_len(),
        "x0": vec1(x0),
        "phi_x": mat(&phi_x), "phi_u": mat(&phi_u), "phi_0": vec1(&phi_0), "h_u": mat(&h_u),
        "k": mat(&k), "offset": vec1(&offset),
        "u_lower": vec1(&bounds.lower), "u_upper": vec1(&bounds.upper),
        "v_p": mat(&p), "v_centre": vec1(&centre),
    });
    let coverage = json!({
        "domain_states": idx, "l_inv": mat(l_inv),
        "samples_whitened": vecs(&samples_w), "p": cov.p(),
        "memory_whitened": vecs(&cov.whitened_memory()),
        "kl_weight": d.kl_weight,
    });
    let settings = json!({
        "r_diag": (0..nu).map(|i| r[(i, i)]).collect::<Vec<_>>(),
        "lambda0": s.lambda0, "lambda_max": s.lambda_max, "omega": s.omega, "k_max": s.k_max,
        "armijo": s.armijo, "beta_max": s.beta_max, "mig_threshold": s.mig_threshold,
        "hold": s.window_control == WindowControl::Hold,
        "tau_rule": format!("{:?}", s.tau_rule).to_lowercase(),
        "tau_penalty": s.tau_penalty,
        "state_limits": c.state_limits().iter().map(|&(i, lo, hi)| json!([i, lo, hi])).collect::<Vec<_>>(),
    });
    let kle3 = json!({
        "j0": d.j0, "kl": d.kl, "mig": c.mig_profile(),
        "mig_tau": d.mig_tau, "delta_norm": d.delta_norm, "lambda": d.lambda, "j_lambda": d.j_lambda,
        "trials": d.line_search_iterations,
    });
    Ok(json!({ "model": model, "coverage": coverage, "settings": settings, "kle3": kle3    }))
}
