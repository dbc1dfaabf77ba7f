//! Importance measures: values against closed forms, and bad input.

use kle3_core::gp::{Rbf, SparseGp};
use kle3_core::linalg::diag;
use kle3_core::{
    GaussianMixture, GpVariance, ImportanceMeasure, Learner, LinearIndependence, Matrix,
    UniformImportance, Vector,
};

fn gp() -> SparseGp {
    let mut gp = SparseGp::new(Rbf::isotropic(2, 0.5, 1.5).unwrap(), 1e-3, 10, 2).unwrap();
    for i in 0..5 {
        let z = Vector::from_vec(vec![i as f64 * 0.3, -0.2 * i as f64]);
        gp.add(&z, &Vector::from_vec(vec![z[0], z[1]])).unwrap();
    }
    gp
}

#[test]
fn linear_independence_and_gp_variance_follow_the_learner() {
    let g = gp();
    let s = vec![
        Vector::from_vec(vec![0.3, -0.2]),
        Vector::from_vec(vec![5.0, 5.0]),
        Vector::from_vec(vec![0.1, 0.4]),
    ];
    let (mut li, mut var) = (vec![0.0; 3], vec![0.0; 3]);
    LinearIndependence.evaluate(&g, &s, &mut li);
    GpVariance.evaluate(&g, &s, &mut var);
    for j in 0..3 {
        let p = g.predict(&s[j]);
        assert!((li[j] - g.novelty(&s[j])).abs() < 1e-14);
        assert!(
            (li[j] - p.variance[0]).abs() < 1e-12,
            "δ is the latent variance"
        );
        assert!(
            (var[j] - 2.0 * p.variance[0]).abs() < 1e-12,
            "summed over 2 outputs"
        );
    }
    assert!(li[0] < 1e-3 && (li[1] - 1.5).abs() < 1e-12);
    let mut u = vec![0.0; 3];
    UniformImportance.evaluate(&g, &s, &mut u);
    assert_eq!(u, vec![1.0; 3]);
}

#[test]
fn gaussian_mixture_density_matches_the_closed_form() {
    let m = GaussianMixture::new(
        vec![0.3, 0.7],
        vec![
            Vector::from_vec(vec![0.5, 0.5]),
            Vector::from_vec(vec![-0.5, 0.0]),
        ],
        vec![
            diag(&[0.04, 0.09]),
            Matrix::from_row_slice(2, 2, &[0.1, 0.02, 0.02, 0.05]),
        ],
    )
    .unwrap();
    let s = Vector::from_vec(vec![0.2, 0.1]);
    let n = |mu: [f64; 2], c: [[f64; 2]; 2]| {
        let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        let (dx, dy) = (s[0] - mu[0], s[1] - mu[1]);
        let q = (c[1][1] * dx * dx - 2.0 * c[0][1] * dx * dy + c[0][0] * dy * dy) / det;
        (-0.5 * q).exp() / (2.0 * std::f64::consts::PI * det.sqrt())
    };
    let expect = 0.3 * n([0.5, 0.5], [[0.04, 0.0], [0.0, 0.09]])
        + 0.7 * n([-0.5, 0.0], [[0.1, 0.02], [0.02, 0.05]]);
    assert!((m.density(&s) - expect).abs() < 1e-12 * expect);
}

#[test]
fn gaussian_mixture_refuses_bad_input() {
    let mu = || vec![Vector::zeros(2)];
    let e = GaussianMixture::new(vec![1.0], mu(), vec![diag(&[1.0, -1.0])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("covariances[0] is not positive definite"), "{e}");
    let e = GaussianMixture::new(vec![-1.0], mu(), vec![diag(&[1.0, 1.0])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("weights[0] = -1"), "{e}");
    let e = GaussianMixture::new(vec![1.0, 1.0], mu(), vec![diag(&[1.0, 1.0])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 weights, 1 means and 1 covariances"), "{e}");
    let e = GaussianMixture::new(vec![1.0], mu(), vec![diag(&[1.0])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("covariances[0]: expected a 2×2 matrix"), "{e}");
}
