//! Riccati solutions with closed forms, stability of the closed loop, and the LQR Lyapunov
//! function along trajectories.

use kle3_core::linalg::diag;
use kle3_core::{
    solve_care, solve_dare, Bounds, EquilibriumPolicy, Integrator, IntegratorWorkspace,
    LinearPlant, LqrPolicy, Matrix, Vector,
};

fn double_integrator() -> (Matrix, Matrix) {
    (
        Matrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        Matrix::from_row_slice(2, 1, &[0.0, 1.0]),
    )
}

#[test]
fn care_double_integrator_matches_closed_form() {
    let (a, b) = double_integrator();
    for (q1, q2, r) in [
        (1.0, 1.0, 1.0),
        (3.0, 0.5, 0.2),
        (100.0, 0.0, 0.01),
        (1e-3, 2.0, 10.0),
    ] {
        let sol = solve_care(&a, &b, &diag(&[q1, q2]), &diag(&[r])).unwrap();
        // p12 = √(q1 r), p22 = √(r (q2 + 2 p12)), p11 = p12 p22 / r
        let p12 = (q1 * r).sqrt();
        let p22 = (r * (q2 + 2.0 * p12)).sqrt();
        let p11 = p12 * p22 / r;
        let p = Matrix::from_row_slice(2, 2, &[p11, p12, p12, p22]);
        let k = Matrix::from_row_slice(1, 2, &[p12 / r, p22 / r]);
        assert!(
            (&sol.p - &p).norm() <= 1e-10 * p.norm(),
            "P {} vs {}",
            sol.p,
            p
        );
        assert!(
            (&sol.k - &k).norm() <= 1e-10 * k.norm(),
            "K {} vs {}",
            sol.k,
            k
        );
    }
}

#[test]
fn dare_scalar_matches_closed_form() {
    // x⁺ = a x + b u: p = q + a²p − a²b²p²/(r + b²p)  ⇒  b²p² + (r − a²r − q b²)p − q r = 0.
    for (a, b, q, r) in [
        (1.0f64, 1.0f64, 1.0f64, 1.0f64),
        (1.5, 0.3, 2.0, 0.1),
        (0.5, 2.0, 1.0, 5.0),
    ] {
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let p = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        let k = a * b * p / (r + b * b * p);
        let sol = solve_dare(&diag(&[a]), &diag(&[b]), &diag(&[q]), &diag(&[r])).unwrap();
        assert!(
            (sol.p[(0, 0)] - p).abs() <= 1e-12 * p,
            "p {} vs {p}",
            sol.p[(0, 0)]
        );
        assert!((sol.k[(0, 0)] - k).abs() <= 1e-12 * k.abs());
    }
}

#[test]
fn closed_loop_eigenvalues_are_stable() {
    // A chain of four unstable first-order modes, actuated at one end.
    let a = Matrix::from_fn(4, 4, |i, j| {
        if i == j {
            0.5
        } else if j == i + 1 {
            1.0
        } else {
            0.0
        }
    });
    let b = Matrix::from_fn(4, 1, |i, _| if i == 3 { 1.0 } else { 0.0 });
    let q = Matrix::identity(4, 4);
    let r = diag(&[0.1]);
    let sol = solve_care(&a, &b, &q, &r).unwrap();
    for l in (&a - &b * &sol.k).complex_eigenvalues().iter() {
        assert!(l.re < 0.0, "continuous closed-loop eigenvalue {l}");
    }
    let ad = Matrix::identity(4, 4) + &a * 0.1;
    let bd = &b * 0.1;
    let sol = solve_dare(&ad, &bd, &q, &r).unwrap();
    for l in (&ad - &bd * &sol.k).complex_eigenvalues().iter() {
        assert!(l.norm() < 1.0, "discrete closed-loop eigenvalue {l}");
    }
}

#[test]
fn lyapunov_decreases_along_lqr_trajectories_of_the_linear_plant() {
    let a = Matrix::from_row_slice(
        3,
        3,
        &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, -2.0, 0.5], // unstable
    );
    let b = Matrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
    let plant = LinearPlant::new(a.clone(), b.clone()).unwrap();
    let x0 = Vector::from_vec(vec![0.3, -0.2, 0.1]); // the equilibrium
    let u0 = Vector::zeros(1);
    let policy = LqrPolicy::continuous(
        &a,
        &b,
        &Matrix::identity(3, 3),
        &diag(&[0.5]),
        &x0,
        &u0,
        Bounds::unbounded(1),
    )
    .unwrap();
    let v = policy.lyapunov().unwrap();
    // The shifted system ẋ = A(x − x₀) + B(u − u₀) in deviation form: simulate e = x − x₀.
    let mut ws = IntegratorWorkspace::new(3);
    let (mut u, mut next) = (Vector::zeros(1), Vector::zeros(3));
    for start in [[1.0, 0.0, 0.0], [0.0, -2.0, 1.0], [0.5, 0.5, -3.0]] {
        let mut e = Vector::from_row_slice(&start);
        let mut x = &e + &x0;
        let mut v_prev = v.value(&x);
        for _ in 0..2000 {
            policy.control(&x, &mut u);
            Integrator::Rk4.step(&plant, &e, &u, 0.005, &mut ws, &mut next);
            e.copy_from(&next);
            x = &e + &x0;
            let v_now = v.value(&x);
            if v_prev > 1e-20 {
                assert!(v_now < v_prev, "V rose from {v_prev:e} to {v_now:e}");
            }
            v_prev = v_now;
        }
        assert!(v_prev < 1e-3 * v.value(&(Vector::from_row_slice(&start) + &x0)));
    }
}

#[test]
fn saturated_lqr_clips_and_zeroes_the_jacobian() {
    let (a, b) = double_integrator();
    let bounds = Bounds::symmetric(1, 0.5).unwrap();
    let policy = LqrPolicy::continuous(
        &a,
        &b,
        &Matrix::identity(2, 2),
        &diag(&[1.0]),
        &Vector::zeros(2),
        &Vector::zeros(1),
        bounds,
    )
    .unwrap();
    let mut u = Vector::zeros(1);
    let mut jac = Matrix::zeros(1, 2);
    let x = Vector::from_vec(vec![10.0, 0.0]);
    policy.control(&x, &mut u);
    assert_eq!(u[0], -0.5);
    policy.jacobian(&x, &mut jac);
    assert_eq!(jac, Matrix::zeros(1, 2));
    let x = Vector::from_vec(vec![0.1, 0.0]);
    policy.control(&x, &mut u);
    policy.jacobian(&x, &mut jac);
    assert!((u[0] + 0.1).abs() < 1e-12); // K = [1, √3]
    assert!((jac[(0, 0)] + 1.0).abs() < 1e-10 && (jac[(0, 1)] + 3f64.sqrt()).abs() < 1e-10);
}
