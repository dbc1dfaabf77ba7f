//! What a file that loads may still get wrong, said as warnings at load time (`kle3 validate`,
//! `kle3 run`): an equilibrium policy whose sampled closed loop at the control period grows, and
//! an `explore_within` box that excludes x(0).

use kle3_core::{EquilibriumPolicy, Plant, Vector};

use super::build::{Experiment, Trial};

impl Experiment {
    /// Records the sampled closed loop's spectral radius ([`sampled_closed_loop_radius`]) of
    /// trial 0 and prints a warning for each check that fails.
    pub(super) fn warn_at_load(&mut self, tr: &Trial) {
        self.closed_loop_radius = sampled_closed_loop_radius(
            tr.world.as_ref(),
            tr.policy.as_ref(),
            &tr.x0,
            self.explore.dt,
        );
        let (rho, diverged) = self.closed_loop_radius;
        if diverged || rho > 1.0 + 1e-6 {
            eprintln!(
                "warning: {}: the equilibrium policy at the control period dt = {} s: the sampled closed loop x⁺ = Φ(x, μ(x)) on the world {} (spectral radius {rho:.6} {}) — a continuous-time design at too coarse a dt, or gains too high for it; a smaller dt or gentler gains",
                self.file.path.display(),
                self.explore.dt,
                if diverged { "diverges from x(0) within 5 s" } else { "grows 5 s after x(0)" },
                if diverged { "at x(0)" } else { "there" },
            );
        }
        // A window never starts while the robot is outside `explore_within`: starting outside
        // it is legal, but a box that excludes x(0) (and so, often, the equilibrium) may mean
        // no exploration at all.
        let names = &tr.world.dims().state_names;
        for &(i, lo, hi) in &self.explore_within {
            let x = tr.x0[i];
            if !(lo..=hi).contains(&x) {
                eprintln!(
                    "warning: {}: x(0) is outside [run] explore_within ({} = {x} ∉ [{lo}, {hi}]): no window starts until the robot is inside it",
                    self.file.path.display(),
                    names[i],
                );
            }
        }
    }
}

/// The sampled closed loop Φ(x) = world.step(x, μ(x), dt) run from `x0` for 5 s (or until it
/// stops moving), then ρ(∂Φ/∂x) where it ended, by central differences (step
/// 1e-6·max(1, |xᵢ|)): the spectral radius at the policy's equilibrium when the loop settles
/// there. When the state becomes non-finite on the way (the loop diverged), ρ at x(0) and
/// `true`.
pub fn sampled_closed_loop_radius(
    world: &dyn Plant,
    policy: &dyn EquilibriumPolicy,
    x0: &Vector,
    dt: f64,
) -> (f64, bool) {
    let (nx, nu) = (world.dims().nx, world.dims().nu);
    let phi = |x: &Vector| {
        let mut u = Vector::zeros(nu);
        policy.control(x, &mut u);
        let mut next = Vector::zeros(nx);
        world.step(x, &u, dt, &mut next);
        next
    };
    let radius_at = |x: &Vector| {
        let mut j = kle3_core::Matrix::zeros(nx, nx);
        for c in 0..nx {
            let h = 1e-6 * x[c].abs().max(1.0);
            let (mut a, mut b) = (x.clone(), x.clone());
            a[c] += h;
            b[c] -= h;
            let d = (phi(&a) - phi(&b)) / (2.0 * h);
            j.set_column(c, &d);
        }
        if j.iter().any(|v| !v.is_finite()) {
            return f64::NAN;
        }
        // NaN (not known) when the eigenvalues do not converge (the quadrotor at its exact
        // hover once hung nalgebra's unbounded iteration here).
        kle3_core::linalg::bounded_eigenvalues(&j)
            .map_or(f64::NAN, |l| l.iter().map(|l| l.norm()).fold(0.0, f64::max))
    };
    let mut x = x0.clone();
    let steps = ((5.0 / dt).round() as usize).min(50_000);
    for _ in 0..steps {
        let next = phi(&x);
        // Non-finite, or a million times farther out than it started: diverged.
        if next.iter().any(|v| !v.is_finite()) || next.norm() > 1e6 * (1.0 + x0.norm()) {
            return (radius_at(x0), true);
        }
        let moved = (&next - &x).norm();
        x = next;
        if moved <= 1e-12 * (1.0 + x.norm()) {
            break;
        }
    }
    (radius_at(&x), false)
}
