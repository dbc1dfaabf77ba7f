//! Exploration happens: a planar double integrator held at the origin by LQR, with a bimodal
//! importance over position, visits both modes under KL-E3 and not under LQR alone, and comes
//! back towards the origin between windows.

mod common;

use common::{bimodal, controller_with_lqr, double_integrator_2d};
use kle3_core::explore::{Kle3Settings, Mode};
use kle3_core::{Integrator, IntegratorWorkspace, Vector};

const BINS: usize = 10;

fn cell(p: f64) -> usize {
    (((p + 1.0) / 2.0 * BINS as f64).floor() as isize).clamp(0, BINS as isize - 1) as usize
}

/// KL(p ‖ visited) over a 10×10 grid of [−1, 1]², both with a 1e-3 floor per cell.
fn histogram_kl(visits: &[(f64, f64)]) -> f64 {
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

/// A stretch on μ between two windows.
#[derive(Debug)]
struct Gap {
    steps: usize,
    v_start: f64,
    v_end: f64,
    /// V fell at every step of the gap.
    monotone: bool,
    /// μ(x) saturated at some step of the gap (V then falls more slowly than the LQR rate).
    saturated: bool,
}

struct Run {
    visits: Vec<(f64, f64)>,
    windows: usize,
    gaps: Vec<Gap>,
    bounds_ok: bool,
}

fn run(explore: bool) -> Run {
    let plant = double_integrator_2d(4.0);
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
    let mut ctl = controller_with_lqr(&plant, &["px", "py"], 0.02, 0.05, 10.0, settings);
    let mut ws = IntegratorWorkspace::new(4);
    let (mut x, mut next, mut u) = (
        Vector::from_vec(vec![0.05, -0.05, 0.0, 0.0]),
        Vector::zeros(4),
        Vector::zeros(2),
    );
    let mut r = Run {
        visits: vec![],
        windows: 0,
        gaps: vec![],
        bounds_ok: true,
    };
    let mut prev_mode = Mode::Equilibrium;
    let mut gap: Option<(usize, f64, f64, bool, bool)> = None;
    for i in 0..2000 {
        let t = i as f64 * 0.02;
        let mode = if explore {
            let d = ctl.step(t, &x, &mut bimodal, &mut u).unwrap();
            if d.planned && d.lambda > 0.0 {
                r.windows += 1;
            }
            d.mode
        } else {
            ctl.policy().control(&x, &mut u);
            Mode::Equilibrium
        };
        r.bounds_ok &= u.iter().all(|v| v.abs() <= 4.0);
        let v = ctl.policy().lyapunov().unwrap().value(&x);
        let exploring = mode == Mode::Exploring;
        let saturated = u.iter().any(|v| v.abs() >= 4.0 * (1.0 - 1e-12));
        if prev_mode == Mode::Exploring && !exploring {
            // A gap on μ starts: (steps, V at start, last V, V fell every step, μ saturated).
            gap = Some((0, v, v, true, saturated));
        } else if !exploring {
            if let Some((n, v0, last, mono, sat)) = gap {
                gap = Some((n + 1, v0, v, mono && v < last, sat || saturated));
            }
        } else if let Some((n, v0, last, mono, sat)) = gap.take() {
            r.gaps.push(Gap {
                steps: n,
                v_start: v0,
                v_end: last,
                monotone: mono,
                saturated: sat,
            });
        }
        prev_mode = mode;
        r.visits.push((x[0], x[1]));
        Integrator::Rk4.step(&plant, &x, &u, 0.02, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    r
}

#[test]
fn kl_e3_visits_both_modes_that_lqr_alone_never_reaches() {
    let lqr = run(false);
    let kle3 = run(true);
    let (kl_lqr, kl_e3) = (histogram_kl(&lqr.visits), histogram_kl(&kle3.visits));
    let near = |v: &[(f64, f64)], cx: f64, cy: f64| {
        v.iter()
            .filter(|(x, y)| (x - cx).hypot(y - cy) < 0.25)
            .count()
    };
    let (a, b) = (near(&kle3.visits, 0.5, 0.5), near(&kle3.visits, -0.5, -0.5));
    // Long unsaturated gaps: the LQR's own decay holds there.
    let long: Vec<&Gap> = kle3
        .gaps
        .iter()
        .filter(|g| g.steps >= 20 && !g.saturated)
        .collect();
    let halved = long.iter().filter(|g| g.v_end <= 0.5 * g.v_start).count();
    eprintln!(
        "KL(p‖visits): LQR {kl_lqr:.3}, KL-E3 {kl_e3:.3}; windows {}; steps near modes {a}, {b}; gaps {} ({} of ≥ 0.4 s unsaturated, V halved in {halved})",
        kle3.windows,
        kle3.gaps.len(),
        long.len()
    );
    assert_eq!(lqr.windows, 0);
    assert_eq!(
        near(&lqr.visits, 0.5, 0.5) + near(&lqr.visits, -0.5, -0.5),
        0,
        "LQR alone stays at the origin"
    );
    assert!(
        a >= 100 && b >= 100,
        "both modes visited for ≥ 100 steps each: {a}, {b}"
    );
    assert!(
        kl_e3 < kl_lqr - 5.0,
        "KL must fall by at least 5 nats: LQR {kl_lqr:.3} vs KL-E3 {kl_e3:.3}"
    );
    assert!(kle3.bounds_ok && lqr.bounds_ok, "controls within ±4");
    // Between windows the robot is on μ and heads back to equilibrium: V falls at every step of
    // every gap, and in gaps of ≥ 0.4 s where μ does not saturate it at least halves (saturated,
    // μ pushes at its limit and V falls more slowly than the LQR's rate).
    assert!(kle3.gaps.len() >= 10, "{} gaps", kle3.gaps.len());
    assert!(
        kle3.gaps.iter().all(|g| g.monotone),
        "V rose inside a gap on μ: {:?}",
        kle3.gaps.iter().find(|g| !g.monotone)
    );
    assert!(
        long.len() >= 5 && halved == long.len(),
        "V halved in {halved} of {} long gaps: {:?}",
        long.len(),
        long.iter().find(|g| g.v_end > 0.5 * g.v_start)
    );
}
