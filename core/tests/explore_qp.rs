//! μ⋆: the clarabel path against the exact clamp, and against an exhaustive active-set oracle
//! (the KKT point) with a non-diagonal R and with the Lyapunov-rate cap.

use kle3_core::explore::{clamp_solution, solve_qp, MuStarProblem, QpStatus};
use kle3_core::{Matrix, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn objective(r: &Matrix, g: &Vector, d: &Vector) -> f64 {
    0.5 * d.dot(&(r * d)) + g.dot(d)
}

/// Exhaustive KKT oracle for small m: every assignment of each axis to {free, at lower, at upper}
/// and of the cap to {inactive, active}; the equality-constrained minimiser of each; the feasible
/// one with multipliers of the right sign is the unique KKT point of the strictly convex QP.
fn kkt_oracle(
    r: &Matrix,
    g: &Vector,
    lo: &Vector,
    hi: &Vector,
    cap: Option<(&Vector, f64)>,
) -> Vector {
    let m = g.len();
    let mut best: Option<(f64, Vector)> = None;
    let caps = if cap.is_some() { 2 } else { 1 };
    for code in 0..3usize.pow(m as u32) {
        for cap_on in 0..caps {
            // Active constraints as rows a·δ = b.
            let mut rows: Vec<(Vector, f64)> = Vec::new();
            let mut c = code;
            for i in 0..m {
                let s = c % 3;
                c /= 3;
                let e = Vector::from_fn(m, |j, _| if j == i { 1.0 } else { 0.0 });
                match s {
                    1 => rows.push((e, lo[i])),
                    2 => rows.push((e, hi[i])),
                    _ => {}
                }
            }
            if cap_on == 1 {
                let (cv, b) = cap.unwrap();
                rows.push((cv.clone(), b));
            }
            let k = rows.len();
            // [R Aᵀ; A 0] [δ; ν] = [−g; b]
            let mut kkt = Matrix::zeros(m + k, m + k);
            let mut rhs = Vector::zeros(m + k);
            kkt.view_mut((0, 0), (m, m)).copy_from(r);
            for (i, (a, b)) in rows.iter().enumerate() {
                for j in 0..m {
                    kkt[(m + i, j)] = a[j];
                    kkt[(j, m + i)] = a[j];
                }
                rhs[m + i] = *b;
            }
            for j in 0..m {
                rhs[j] = -g[j];
            }
            let Some(sol) = kkt.lu().solve(&rhs) else {
                continue;
            };
            let d = sol.rows(0, m).clone_owned();
            let feasible = (0..m).all(|i| d[i] >= lo[i] - 1e-9 && d[i] <= hi[i] + 1e-9)
                && cap.is_none_or(|(cv, b)| cv.dot(&d) <= b + 1e-9);
            // Multipliers: Rδ + g + Σ νᵢ aᵢ = 0 with ν ≥ 0 for "≤" rows (upper, cap), ν ≤ 0 for lower.
            let mut signs_ok = true;
            let mut c = code;
            let mut idx = 0;
            for _ in 0..m {
                let s = c % 3;
                c /= 3;
                if s != 0 {
                    let nu = sol[m + idx];
                    signs_ok &= if s == 2 { nu >= -1e-9 } else { nu <= 1e-9 };
                    idx += 1;
                }
            }
            if cap_on == 1 {
                signs_ok &= sol[m + idx] >= -1e-9;
            }
            if feasible && signs_ok {
                let f = objective(r, g, &d);
                if best.as_ref().is_none_or(|(bf, _)| f < *bf) {
                    best = Some((f, d));
                }
            }
        }
    }
    best.expect("a KKT point exists").1
}

fn random_spd(rng: &mut ChaCha8Rng, m: usize, diagonal: bool) -> Matrix {
    if diagonal {
        return Matrix::from_diagonal(&Vector::from_fn(m, |_, _| rng.random_range(0.05..20.0)));
    }
    let l = Matrix::from_fn(m, m, |_, _| rng.random_range(-1.0..1.0));
    &l * l.transpose() + Matrix::identity(m, m) * 0.2
}

fn random_box(rng: &mut ChaCha8Rng, m: usize) -> (Vector, Vector) {
    // μ inside the box: δ-bounds straddle 0.
    let lo = Vector::from_fn(m, |_, _| -rng.random_range(0.01..2.0));
    let hi = Vector::from_fn(m, |_, _| rng.random_range(0.01..2.0));
    (lo, hi)
}

#[test]
fn clarabel_equals_the_clamp_on_1000_random_diagonal_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let m = rng.random_range(1..=4);
        let r = random_spd(&mut rng, m, true);
        let g = Vector::from_fn(m, |_, _| rng.random_range(-30.0..30.0));
        let (lo, hi) = random_box(&mut rng, m);
        let mut clamp = Vector::zeros(m);
        clamp_solution(&r.diagonal(), &g, &lo, &hi, &mut clamp);
        let mut qp = Vector::zeros(m);
        let prob = MuStarProblem {
            r: &r,
            g: &g,
            lower: &lo,
            upper: &hi,
            cap: None,
        };
        let status = solve_qp(&prob, &r.clone().try_inverse().unwrap(), &mut qp);
        assert!(
            matches!(status, QpStatus::Solved | QpStatus::AlmostSolved),
            "{status:?}"
        );
        let err = (&qp - &clamp).amax();
        worst = worst.max(err);
        assert!(err < 1e-7, "clarabel {qp} vs clamp {clamp}");
    }
    eprintln!("worst |clarabel − clamp| = {worst:.2e}");
}

#[test]
fn clarabel_finds_the_kkt_point_with_a_full_r_and_with_the_lyapunov_cap() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut capped = 0;
    for trial in 0..400 {
        let m = rng.random_range(1..=3);
        let r = random_spd(&mut rng, m, trial % 4 == 0);
        let g = Vector::from_fn(m, |_, _| rng.random_range(-10.0..10.0));
        let (lo, hi) = random_box(&mut rng, m);
        let c = Vector::from_fn(m, |_, _| rng.random_range(-3.0..3.0));
        let beta_max = rng.random_range(0.0..2.0);
        let cap = (trial % 2 == 1).then_some((&c, beta_max));
        let mut qp = Vector::zeros(m);
        let prob = MuStarProblem {
            r: &r,
            g: &g,
            lower: &lo,
            upper: &hi,
            cap,
        };
        let status = solve_qp(&prob, &r.clone().try_inverse().unwrap(), &mut qp);
        assert!(
            matches!(status, QpStatus::Solved | QpStatus::AlmostSolved),
            "{status:?}"
        );
        let oracle = kkt_oracle(&r, &g, &lo, &hi, cap);
        assert!(
            (&qp - &oracle).amax() < 1e-6,
            "trial {trial}: clarabel {qp} vs KKT point {oracle}"
        );
        assert!(
            (0..m).all(|i| qp[i] >= lo[i] && qp[i] <= hi[i]),
            "bounds hold exactly"
        );
        if let Some((cv, b)) = cap {
            assert!(cv.dot(&qp) <= b + 1e-12, "cap holds");
            if (cv.dot(&qp) - b).abs() < 1e-6 {
                capped += 1;
            }
        }
    }
    assert!(capped > 20, "the cap was active in only {capped} problems");
}

#[test]
fn the_capped_clamp_is_the_kkt_point_on_2000_random_diagonal_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut capped, mut worst) = (0, 0.0f64);
    let mut scratch = Vec::new();
    for trial in 0..2000 {
        let m = rng.random_range(1..=4);
        let r = random_spd(&mut rng, m, true);
        let g = Vector::from_fn(m, |_, _| rng.random_range(-10.0..10.0));
        let (lo, hi) = random_box(&mut rng, m);
        let c = Vector::from_fn(m, |_, _| rng.random_range(-3.0..3.0));
        let beta_max = rng.random_range(0.0..2.0);
        let prob = MuStarProblem {
            r: &r,
            g: &g,
            lower: &lo,
            upper: &hi,
            cap: Some((&c, beta_max)),
        };
        let mut delta = Vector::zeros(m);
        kle3_core::explore::clamp_with_cap(&r.diagonal(), &prob, &mut scratch, &mut delta);
        let oracle = kkt_oracle(&r, &g, &lo, &hi, Some((&c, beta_max)));
        let err = (&delta - &oracle).amax();
        worst = worst.max(err);
        assert!(err < 1e-10, "trial {trial}: {delta} vs KKT point {oracle}");
        assert!((0..m).all(|i| delta[i] >= lo[i] && delta[i] <= hi[i]));
        assert!(c.dot(&delta) <= beta_max + 1e-12, "cap holds");
        if (c.dot(&delta) - beta_max).abs() < 1e-9 {
            capped += 1;
        }
    }
    eprintln!("worst |capped clamp − KKT| = {worst:.2e}, cap active in {capped}");
    assert!(capped > 200, "the cap was active in only {capped} problems");
}
