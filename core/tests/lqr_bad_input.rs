//! Every way an LQR problem can be wrong gets an error that names the input and the reason.

use kle3_core::linalg::diag;
use kle3_core::{solve_care, solve_dare, Bounds, LqrError, LqrPolicy, Matrix, Vector};

fn di() -> (Matrix, Matrix, Matrix, Matrix) {
    (
        Matrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        Matrix::from_row_slice(2, 1, &[0.0, 1.0]),
        Matrix::identity(2, 2),
        diag(&[1.0]),
    )
}

fn care_err(a: &Matrix, b: &Matrix, q: &Matrix, r: &Matrix) -> String {
    let e = solve_care(a, b, q, r).expect_err("must be refused");
    let d = solve_dare(a, b, q, r)
        .expect_err("must be refused by the DARE too")
        .to_string();
    let c = e.to_string();
    // Both solvers name the same input for shape and definiteness errors.
    if !matches!(
        e,
        LqrError::NotStabilizable { .. } | LqrError::NotDetectableOnBoundary { .. }
    ) {
        assert_eq!(c, d);
    }
    c
}

#[test]
fn non_square_a_is_refused() {
    let (_, b, q, r) = di();
    let msg = care_err(&Matrix::zeros(2, 3), &b, &q, &r);
    assert!(
        msg.contains("A: expected a square matrix, got 2×3"),
        "{msg}"
    );
}

#[test]
fn mismatched_b_q_r_are_refused() {
    let (a, b, q, r) = di();
    let msg = care_err(&a, &Matrix::zeros(3, 1), &q, &r);
    assert!(msg.contains("B: expected a 2×1 matrix, got 3×1"), "{msg}");
    let msg = care_err(&a, &b, &Matrix::identity(3, 3), &r);
    assert!(msg.contains("Q: expected a 2×2 matrix, got 3×3"), "{msg}");
    let msg = care_err(&a, &b, &q, &Matrix::identity(2, 2));
    assert!(msg.contains("R: expected a 1×1 matrix, got 2×2"), "{msg}");
    let msg = care_err(&a, &Matrix::zeros(2, 0), &q, &Matrix::zeros(0, 0));
    assert!(msg.contains("B: expected a 2×1 matrix, got 2×0"), "{msg}");
}

#[test]
fn q_not_psd_and_r_not_pd_are_refused() {
    let (a, b, _, r) = di();
    let msg = care_err(&a, &b, &diag(&[1.0, -0.5]), &r);
    assert!(
        msg.contains("Q is not positive semidefinite") && msg.contains("-5e-1"),
        "{msg}"
    );
    let msg = care_err(
        &a,
        &b,
        &Matrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]),
        &r,
    );
    assert!(msg.contains("Q is not symmetric"), "{msg}");
    let (_, _, q, _) = di();
    let msg = care_err(&a, &b, &q, &diag(&[0.0]));
    assert!(msg.contains("R is not positive definite"), "{msg}");
    let msg = care_err(&a, &b, &q, &diag(&[-1.0]));
    assert!(msg.contains("R is not positive definite"), "{msg}");
}

#[test]
fn non_finite_entries_are_refused() {
    let (mut a, b, q, r) = di();
    a[(1, 0)] = f64::NAN;
    let msg = care_err(&a, &b, &q, &r);
    assert!(msg.contains("A[1,0] is NaN"), "{msg}");
}

#[test]
fn unstabilisable_pair_is_refused_with_the_mode() {
    // x₂ is unstable (ẋ₂ = x₂) and not actuated.
    let a = Matrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    let b = Matrix::from_row_slice(2, 1, &[1.0, 0.0]);
    let e = solve_care(&a, &b, &Matrix::identity(2, 2), &diag(&[1.0])).unwrap_err();
    assert!(
        matches!(e, LqrError::NotStabilizable { re, .. } if (re - 1.0).abs() < 1e-12),
        "{e}"
    );
    assert!(e.to_string().contains("not stabilisable"), "{e}");
    let e = solve_dare(&(a * 2.0), &b, &Matrix::identity(2, 2), &diag(&[1.0])).unwrap_err();
    assert!(
        matches!(e, LqrError::NotStabilizable { re, .. } if (re - 2.0).abs() < 1e-12),
        "{e}"
    );
}

#[test]
fn unpenalised_free_cart_position_is_refused() {
    // Double integrator with Q = diag(0, 1): position is a mode at λ = 0 that Q cannot see.
    let (a, b, _, r) = di();
    let e = solve_care(&a, &b, &diag(&[0.0, 1.0]), &r).unwrap_err();
    assert!(matches!(e, LqrError::NotDetectableOnBoundary { .. }), "{e}");
    assert!(e.to_string().contains("imaginary axis"), "{e}");
}

#[test]
fn policy_with_wrong_target_length_is_refused() {
    let (a, b, q, r) = di();
    let e = LqrPolicy::continuous(
        &a,
        &b,
        &q,
        &r,
        &Vector::zeros(3),
        &Vector::zeros(1),
        Bounds::unbounded(1),
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "x0: expected length 2, got 3");
    let e = LqrPolicy::continuous(
        &a,
        &b,
        &q,
        &r,
        &Vector::zeros(2),
        &Vector::zeros(1),
        Bounds::unbounded(2),
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "control bounds: expected length 1, got 2");
}

#[test]
fn inverted_bounds_are_refused() {
    let e = Bounds::new(Vector::from_vec(vec![1.0]), Vector::from_vec(vec![-1.0])).unwrap_err();
    assert_eq!(e.to_string(), "bounds[0] is inverted: lower 1 > upper -1");
}

#[test]
fn a_tiny_positive_weight_on_a_free_mode_is_accepted() {
    // Regression: the detectability pre-check once refused q = 1e-6 on a free integrator.
    let (a, b, _, r) = di();
    let sol = solve_care(&a, &b, &diag(&[1e-6, 1.0]), &r).unwrap();
    assert!(sol.closed_loop < 0.0 && sol.residual < 1e-10);
}
