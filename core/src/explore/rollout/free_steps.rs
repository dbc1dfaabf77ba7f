//! The steps after a trial window (all of them without one) for a linear model under an affine
//! μ ([`Problem::linear_step`], [`crate::policy::EquilibriumPolicy::affine`]): loops on slices
//! with nx fixed at compile time, the generic loop's arithmetic in its order (identical bits).

use super::{ClosedLoop, LimitBox, LinearStep, Problem, Traj};
use crate::policy::AffinePolicy;
use crate::small;

/// The free steps of a fused rollout: without a running cost and with nx fixed at compile time
/// [`free_steps_lean`], else [`free_steps`].
#[allow(clippy::too_many_arguments)]
pub(super) fn free_steps_fused<const N: usize>(
    t: &mut Traj,
    p: &Problem,
    a: &AffinePolicy,
    ls: &LinearStep,
    cl: Option<&ClosedLoop>,
    (from, to): (usize, usize),
    limits: bool,
    zero_cost: bool,
) -> Option<usize> {
    if N > 0 && zero_cost {
        // A trial's loop and the nominal rollout's compiled apart (they store different things).
        match limits {
            true => free_steps_lean::<N, true>(t, p, a, ls, cl, (from, to)),
            false => free_steps_lean::<N, false>(t, p, a, ls, cl, (from, to)),
        }
    } else {
        free_steps::<N>(t, p, a, ls, cl, (from, to), limits, zero_cost)
    }
}

/// [`free_steps`] (the same arithmetic in the same order, identical bits) for N > 0 without a
/// running cost, the state carried in registers: a trial (`LIMITS`) stores only what J reads —
/// v_k, x_H and cum_H — the nominal rollout u_k, μ(x_k), whether μ saturated, every x_k and
/// cum_k too.
#[inline(always)]
fn free_steps_lean<const N: usize, const LIMITS: bool>(
    t: &mut Traj,
    p: &Problem,
    a: &AffinePolicy,
    ls: &LinearStep,
    cl: Option<&ClosedLoop>,
    (from, to): (usize, usize),
) -> Option<usize> {
    let mut x: [f64; N] = t.xs[from].as_slice().try_into().expect("length N");
    let mut x_base = x;
    let mut base = from;
    let (h, store) = (p.h, !LIMITS);
    // No running cost: cum stays at its value at `from`, as in [`free_steps`].
    let cum_from = t.cum[from];
    let (phi_0, phi_x, phi_u) = (ls.phi_0.as_slice(), ls.phi_x(), ls.phi_u());
    // φ₀ and Φ_x's columns on the stack for `step_fixed` (measured on the cart, alternated in
    // one process: the nominal rollout's free steps 5–8 % faster, a trial's 1–5 %).
    let phi_0_n: [f64; N] = phi_0.try_into().expect("length N");
    let mut phi_x_cols = [[0.0f64; N]; N];
    for (c, col) in phi_x_cols.iter_mut().zip(phi_x.chunks_exact(N)) {
        *c = col.try_into().expect("length N");
    }
    // A trial's state limits as a box, tested without branches: on the cart (four limits) the
    // line search 0.89× of the loop over the list (`tools/bench/ab_builds.py`, 30 and 40 pairs).
    let check = LIMITS && p.limit_box.any();
    let lim = p.limit_box.fixed::<N>();
    // A trial (`LIMITS`) keeps μ(x_k) on the stack and stores neither u_k nor whether μ
    // saturated, and counts its steps once: nothing reads them after its free steps (the next
    // trial keeps only steps inside its own, shorter window). Alternated in one process on the
    // cart: the line search 1.2–1.7 µs (7–8 %) faster.
    let nu = a.gain_rows().len() / N;
    let mut mu_trial = [0.0f64; small::MAX_FIXED];
    if LIMITS {
        t.steps += to - from;
    }
    for k in from..to {
        let mu = if LIMITS {
            &mut mu_trial[..nu]
        } else {
            t.steps += 1;
            t.mus[k].as_mut_slice()
        };
        let mut next = [0.0; N];
        let free = match cl {
            // μ(x_k) and x_{k+1} in one pass, μ kept in registers on the step's chain.
            None => a.step_fixed::<N>(&phi_0_n, &phi_x_cols, phi_u, &x, mu, &mut next),
            Some(cl) => {
                let free = a.control_fixed::<N>(&x, mu);
                if free {
                    let (an, dn) = cl.power(k + 1 - base);
                    small::gemv_affine_fixed::<N>(dn, an, &x_base, &mut next);
                } else {
                    small::gemv_acc2_fixed::<N>(phi_0, (phi_x, &x), (phi_u, mu), &mut next);
                    base = k + 1;
                    x_base = next;
                }
                free
            }
        };
        if !LIMITS {
            t.unsaturated[k] = free;
            for (u, m) in t.us[k].iter_mut().zip(mu.iter()) {
                *u = *m;
            }
        }
        if k >= 1 {
            p.domain.project_slices(&x, mu, t.vs[k - 1].as_mut_slice());
        }
        x = next;
        if store || k + 1 == h {
            t.xs[k + 1].as_mut_slice().copy_from_slice(&x);
            t.cum[k + 1] = cum_from;
        }
        if check && !LimitBox::inside_n::<N>(&x, &lim) {
            // The steps after the refused one were counted and are not run.
            t.steps -= to - k - 1;
            return Some(k);
        }
    }
    None
}

/// Steps `from..to` (`to` = H, or a part of them for a nominal rollout without the closed
/// loop's powers, whose x_k are all stored) of [`Traj::simulate`] under μ alone (after the window, or all of them
/// without one) for a linear model under an affine μ, nx = N fixed at compile time (0: run
/// time): μ(x_k), v_k, the running cost, x_{k+1} = φ₀ + Φ_x x_k + Φ_u μ(x_k), with the generic
/// loop's arithmetic in its order. With `cl`, the closed loop's powers instead while μ is
/// unsaturated since the base step b (first `from`): x_{k+1} = A^{k+1−b} x_b + d_{k+1−b}
/// ([`ClosedLoop`]), each step independent of the previous one; a step where μ(x_k) saturates
/// is one affine step, and the next one is the new base. With `limits`, returns the first step
/// whose x_{k+1} leaves a state limit.
#[allow(clippy::too_many_arguments)]
fn free_steps<const N: usize>(
    t: &mut Traj,
    p: &Problem,
    a: &AffinePolicy,
    ls: &LinearStep,
    cl: Option<&ClosedLoop>,
    (from, to): (usize, usize),
    limits: bool,
    zero_cost: bool,
) -> Option<usize> {
    let dt = p.dt;
    // The closed loop's base state x_b and step b (kept up to date only with `cl`).
    let mut x_base = std::mem::take(&mut t.x_from);
    if cl.is_some() {
        x_base.copy_from(&t.xs[from]);
    }
    let mut base = from;
    let mut refused = None;
    for k in from..to {
        t.steps += 1;
        let (head, tail) = t.xs.split_at_mut(k + 1);
        let (x, next) = (&head[k], &mut tail[0]);
        let mu = &mut t.mus[k];
        let free = a.control_fixed::<N>(x.as_slice(), mu.as_mut_slice());
        t.unsaturated[k] = free;
        // Element by element: a slice copy is a memcpy call, for a control of a few entries.
        for (u, m) in t.us[k].iter_mut().zip(mu.iter()) {
            *u = *m;
        }
        if k >= 1 {
            p.domain.project(x, mu, &mut t.vs[k - 1]);
        }
        t.cum[k + 1] = if zero_cost {
            t.cum[k]
        } else {
            t.cum[k] + dt * p.cost.running(x, mu)
        };
        match cl {
            Some(cl) if free => {
                let (an, dn) = cl.power(k + 1 - base);
                small::gemv_affine_fixed::<N>(dn, an, x_base.as_slice(), next.as_mut_slice());
            }
            _ => {
                small::gemv_acc2_fixed::<N>(
                    ls.phi_0.as_slice(),
                    (ls.phi_x(), x.as_slice()),
                    (ls.phi_u(), mu.as_slice()),
                    next.as_mut_slice(),
                );
                if cl.is_some() {
                    // Saturated: not on the closed loop; x_{k+1} becomes the base.
                    base = k + 1;
                    x_base.copy_from(next);
                }
            }
        }
        if limits && !p.inside_limits(next.as_slice()) {
            refused = Some(k);
            break;
        }
    }
    t.x_from = x_base;
    refused
}
