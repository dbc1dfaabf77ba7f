//! The exploratory control μ⋆ (docs/design.md, cycle step 6, the paper's eq. (policy)) as a QP in the
//! deviation δ = u − μ(x):
//!
//!   min_δ ½ δᵀRδ + gᵀδ,  g = h(x)ᵀρ,
//!   s.t. u_min − μ ≤ δ ≤ u_max − μ,  and optionally  c δ ≤ β_max with c = V_x h(x).
//!
//! Unconstrained: δ = −R⁻¹g. Diagonal R with box bounds only: the exact per-axis clamp
//! δᵢ = clamp(−gᵢ/Rᵢᵢ, loᵢ, hiᵢ). Otherwise clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::linalg::{Matrix, Vector};

/// How μ⋆ was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QpStatus {
    /// No μ⋆ was computed this cycle.
    #[default]
    NotRun,
    /// Diagonal R, box bounds only: exact clamp.
    Clamp,
    /// Diagonal R, box bounds and the Lyapunov-rate cap: exact, by the cap's multiplier
    /// ([`clamp_with_cap`]).
    ClampCapped,
    /// clarabel solved the QP.
    Solved,
    /// clarabel solved it to reduced accuracy (accepted).
    AlmostSolved,
    /// clarabel failed; the saturated unconstrained solution was used instead.
    Fallback,
}

/// The data of one μ⋆ problem (all in the units of u; g in cost per unit u per second).
pub struct MuStarProblem<'a> {
    /// R (nu×nu, SPD).
    pub r: &'a Matrix,
    /// g = h(x)ᵀρ (length nu).
    pub g: &'a Vector,
    /// Lower bounds on δ: u_min − μ(x) (length nu, may be −∞).
    pub lower: &'a Vector,
    /// Upper bounds on δ: u_max − μ(x) (length nu, may be +∞).
    pub upper: &'a Vector,
    /// Optional Lyapunov-rate cap (c = V_x h(x), β_max): c δ ≤ β_max.
    pub cap: Option<(&'a Vector, f64)>,
}

/// Diagonal-R clamp: δᵢ = clamp(−gᵢ/Rᵢᵢ, loᵢ, hiᵢ). Exact for a diagonal R and box bounds.
pub fn clamp_solution(
    r_diag: &Vector,
    g: &Vector,
    lower: &Vector,
    upper: &Vector,
    delta: &mut Vector,
) {
    for i in 0..g.len() {
        delta[i] = (-g[i] / r_diag[i]).clamp(lower[i], upper[i]);
    }
}

/// The exact QP solution for a diagonal R, box bounds and the cap c δ ≤ β_max (`p.cap`; without
/// it this is [`clamp_solution`]). KKT with the cap's multiplier ν ≥ 0:
///   δᵢ(ν) = clamp(−(gᵢ + ν cᵢ)/Rᵢᵢ, loᵢ, hiᵢ),  ν = 0 if c δ(0) ≤ β_max, else c δ(ν) = β_max.
/// c δ(ν) is continuous, piecewise linear and non-increasing in ν, with a breakpoint where a
/// component reaches a bound: the segment holding β_max is found by walking the sorted
/// breakpoints and ν by one linear interpolation on it. A solution exists whenever 0 is in the
/// box and β_max ≥ 0 (δ → the box corner that minimises c δ, ≤ 0, as ν → ∞); if not, δ is the
/// corner, the closest to the cap the box allows. `scratch` holds up to 2·nu breakpoints.
pub fn clamp_with_cap(
    r_diag: &Vector,
    p: &MuStarProblem<'_>,
    scratch: &mut Vec<f64>,
    delta: &mut Vector,
) {
    let at = |nu: f64, delta: &mut Vector| {
        let c = p.cap.map(|(c, _)| c);
        for i in 0..p.g.len() {
            let ci = c.map_or(0.0, |c| c[i]);
            delta[i] = (-(p.g[i] + nu * ci) / r_diag[i]).clamp(p.lower[i], p.upper[i]);
        }
    };
    at(0.0, delta);
    let Some((c, beta_max)) = p.cap else {
        return;
    };
    let rate = |nu: f64| -> f64 {
        (0..p.g.len())
            .map(|i| c[i] * (-(p.g[i] + nu * c[i]) / r_diag[i]).clamp(p.lower[i], p.upper[i]))
            .sum()
    };
    if c.dot(delta) <= beta_max {
        return;
    }
    // Breakpoints ν > 0 where −(gᵢ + ν cᵢ)/Rᵢᵢ meets loᵢ or hiᵢ.
    scratch.clear();
    for i in 0..p.g.len() {
        if c[i] != 0.0 {
            for b in [p.lower[i], p.upper[i]] {
                let nu = (-r_diag[i] * b - p.g[i]) / c[i];
                if b.is_finite() && nu > 0.0 && nu.is_finite() {
                    scratch.push(nu);
                }
            }
        }
    }
    scratch.sort_by(f64::total_cmp);
    let (mut nu0, mut f0) = (0.0, c.dot(delta));
    for k in 0..=scratch.len() {
        // The segment [ν₀, ν₁]; past the last breakpoint c δ(ν) is linear to its limit.
        let nu1 = scratch
            .get(k)
            .copied()
            .unwrap_or(if nu0 > 0.0 { 2.0 * nu0 } else { 1.0 });
        let f1 = rate(nu1);
        if f1 <= beta_max || k == scratch.len() {
            let slope = (f1 - f0) / (nu1 - nu0);
            let nu = if slope < 0.0 {
                nu0 + (beta_max - f0) / slope
            } else {
                nu1
            };
            at(nu.max(nu0), delta);
            // Rounding may leave c δ a few ulps above β_max: scale towards 0 (feasible).
            enforce_cap(p, delta);
            return;
        }
        (nu0, f0) = (nu1, f1);
    }
}

/// Saturated unconstrained solution: δ = clamp(−R⁻¹g) with the R⁻¹ given, then scaled towards 0
/// until the cap holds (0 is feasible: μ(x) lies inside the box). Feasible, not optimal for a
/// non-diagonal R: the fallback when clarabel fails.
pub fn saturated_unconstrained(r_inv: &Matrix, p: &MuStarProblem<'_>, delta: &mut Vector) {
    delta.gemv(-1.0, r_inv, p.g, 0.0);
    for i in 0..delta.len() {
        delta[i] = delta[i].clamp(p.lower[i], p.upper[i]);
    }
    enforce_cap(p, delta);
}

fn enforce_cap(p: &MuStarProblem<'_>, delta: &mut Vector) {
    if let Some((c, beta_max)) = p.cap {
        let rate = c.dot(delta);
        if rate > beta_max && rate > 0.0 {
            *delta *= (beta_max.max(0.0) / rate).min(1.0);
        }
    }
}

/// Solves the QP with clarabel (presolve off, quiet). Returns the status; `delta` holds the
/// solution, or the saturated unconstrained fallback when clarabel fails.
pub fn solve_qp(p: &MuStarProblem<'_>, r_inv: &Matrix, delta: &mut Vector) -> QpStatus {
    let m = p.g.len();
    // P: upper triangle of R in CSC.
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..m {
        for i in 0..=j {
            let v = 0.5 * (p.r[(i, j)] + p.r[(j, i)]);
            if v != 0.0 {
                pi.push(i);
                pj.push(j);
                pv.push(v);
            }
        }
    }
    let pm = CscMatrix::new_from_triplets(m, m, pi, pj, pv);
    let q: Vec<f64> = p.g.iter().copied().collect();
    // A δ + s = b, s ≥ 0: rows δᵢ ≤ hiᵢ, −δᵢ ≤ −loᵢ (finite bounds only), c δ ≤ β_max.
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    for i in 0..m {
        if p.upper[i].is_finite() {
            ai.push(row);
            aj.push(i);
            av.push(1.0);
            b.push(p.upper[i]);
            row += 1;
        }
        if p.lower[i].is_finite() {
            ai.push(row);
            aj.push(i);
            av.push(-1.0);
            b.push(-p.lower[i]);
            row += 1;
        }
    }
    if let Some((c, beta_max)) = p.cap {
        for (i, &ci) in c.iter().enumerate() {
            if ci != 0.0 {
                ai.push(row);
                aj.push(i);
                av.push(ci);
            }
        }
        b.push(beta_max);
        row += 1;
    }
    let am = CscMatrix::new_from_triplets(row, m, ai, aj, av);
    let cones = [SupportedConeT::NonnegativeConeT(row)];
    // Tight tolerances: these QPs have at most 2·nu + 1 rows, so the extra iterations are cheap
    // and the solution agrees with the exact clamp to 1e-9 where both apply.
    let settings = DefaultSettings {
        verbose: false,
        presolve_enable: false,
        tol_gap_abs: 1e-12,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        tol_ktratio: 1e-10,
        ..DefaultSettings::default()
    };
    let status = match DefaultSolver::new(&pm, &q, &am, &b, &cones, settings) {
        Ok(mut solver) => {
            solver.solve();
            match solver.solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved
                    if solver.solution.x.iter().all(|v| v.is_finite()) =>
                {
                    for i in 0..m {
                        delta[i] = solver.solution.x[i];
                    }
                    if solver.solution.status == SolverStatus::Solved {
                        QpStatus::Solved
                    } else {
                        QpStatus::AlmostSolved
                    }
                }
                _ => QpStatus::Fallback,
            }
        }
        Err(_) => QpStatus::Fallback,
    };
    if status == QpStatus::Fallback {
        saturated_unconstrained(r_inv, p, delta);
    } else {
        // Interior-point solutions may sit 1e-9 outside a bound: clamp them in.
        for i in 0..m {
            delta[i] = delta[i].clamp(p.lower[i], p.upper[i]);
        }
        enforce_cap(p, delta);
    }
    status
}
