//! The μ⋆ pass's slice forms (the clamp, the saturated proxy and MIG's sum at every step,
//! `plan.rs`): the bits of the vector forms they stand in for.

use super::plan;
use crate::explore::mu_star::{clamp_solution, saturated_unconstrained, MuStarProblem};
use crate::linalg::{Matrix, Vector};
use crate::splitmix::SplitMix64;

/// One uniform number in [0, 1).
fn unit(rng: &mut SplitMix64) -> f64 {
    let mut x = [0.0];
    rng.fill_unit(&mut x);
    x[0]
}

#[test]
fn the_slice_forms_of_mu_star_give_the_vector_forms_bits() {
    // μ⋆ at every step runs on slices (plan::clamp_solution_slices,
    // plan::unconstrained_clamped_slices); they must give clamp_solution's and
    // saturated_unconstrained's δ bit for bit, with the box formed as lower − μ, upper − μ —
    // for nu = 1..6, inside the box and saturated at either side, and R⁻¹ dense.
    let mut rng = SplitMix64::new(7);
    let mut u = |a: f64, b: f64| a + (b - a) * unit(&mut rng);
    let (mut saturated, mut inside) = (0, 0);
    for case in 0..3000 {
        let nu = 1 + case % 6;
        let lower = Vector::from_fn(nu, |_, _| u(-3.0, -0.5));
        let upper = Vector::from_fn(nu, |_, _| u(0.5, 3.0));
        let mu = Vector::from_fn(nu, |i, _| u(lower[i], upper[i]));
        let g = Vector::from_fn(nu, |_, _| u(-5.0, 5.0) * 10f64.powf(u(-3.0, 1.0)));
        let r_diag = Vector::from_fn(nu, |_, _| u(0.01, 2.0));
        let a = Matrix::from_fn(nu, nu, |_, _| u(-1.0, 1.0));
        let r = &a * a.transpose() + Matrix::from_diagonal(&r_diag);
        let r_inv = r.clone().try_inverse().unwrap();
        let lo = &lower - &mu;
        let hi = &upper - &mu;
        let mut want = Vector::zeros(nu);
        let mut got = vec![0.0; nu];
        clamp_solution(&r_diag, &g, &lo, &hi, &mut want);
        plan::clamp_solution_slices(
            r_diag.as_slice(),
            g.as_slice(),
            lower.as_slice(),
            upper.as_slice(),
            mu.as_slice(),
            &mut got,
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got), bits(want.as_slice()), "clamp, case {case}");
        let prob = MuStarProblem {
            r: &r,
            g: &g,
            lower: &lo,
            upper: &hi,
            cap: None,
        };
        saturated_unconstrained(&r_inv, &prob, &mut want);
        plan::unconstrained_clamped_slices(
            r_inv.as_slice(),
            g.as_slice(),
            lower.as_slice(),
            upper.as_slice(),
            mu.as_slice(),
            &mut got,
        );
        assert_eq!(bits(&got), bits(want.as_slice()), "proxy, case {case}");
        for i in 0..nu {
            if want[i] == lo[i] || want[i] == hi[i] {
                saturated += 1;
            } else {
                inside += 1;
            }
        }
    }
    assert!(
        saturated > 1000 && inside > 1000,
        "{saturated} saturated, {inside} inside"
    );
}

#[test]
fn the_mig_sum_has_nalgebras_dot_bits() {
    // MIG(t_k) = gᵀδ at every step sums the products as nalgebra's `dot` does (plan::
    // dot_as_nalgebra): the same bits for 1..12 entries, with signed zeros (−0 products, whose
    // sum from +0 is +0), mixed signs and magnitudes 10^±8.
    let mut rng = SplitMix64::new(3);
    let mut u = || unit(&mut rng);
    for case in 0..4000 {
        let n = 1 + case % 12;
        let mut v = |_: usize, _: usize| match (u() * 8.0) as u32 {
            0 => -0.0,
            1 => 0.0,
            _ => (u() - 0.5) * 10f64.powf(u() * 16.0 - 8.0),
        };
        let (a, b) = (Vector::from_fn(n, &mut v), Vector::from_fn(n, &mut v));
        assert_eq!(
            plan::dot_as_nalgebra(&a, &b).to_bits(),
            a.dot(&b).to_bits(),
            "case {case}: {a:?} · {b:?}"
        );
    }
}
