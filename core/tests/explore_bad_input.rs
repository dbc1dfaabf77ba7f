//! Bad input to the controller: clear errors at construction, and NaN/∞ during a cycle falls
//! back to μ with the reason recorded while the next cycle proceeds.

mod common;

use common::{bimodal, double_integrator_2d, lqr, quad_cost};
use kle3_core::explore::{
    ControllerError, Fallback, Kle3Controller, Kle3Settings, Mode, SearchDomain,
};
use kle3_core::linalg::diag;
use kle3_core::{Bounds, Dims, Matrix, Plant, Vector};

fn build(
    sigma: &Matrix,
    r: &Matrix,
    settings: Kle3Settings,
) -> Result<Kle3Controller, ControllerError> {
    let plant = double_integrator_2d(4.0);
    let d = plant.dims().clone();
    let domain = SearchDomain::new(&d, &[("px", -1.0, 1.0), ("py", -1.0, 1.0)]).unwrap();
    Kle3Controller::new(
        Box::new(plant.clone()),
        Box::new(lqr(&plant, 1.0, 1.0)),
        Box::new(quad_cost(4, 2, 0.5, 0.1, 1.0)),
        domain,
        sigma,
        r,
        settings,
    )
}

fn err(sigma: &Matrix, r: &Matrix, settings: Kle3Settings) -> String {
    build(sigma, r, settings)
        .err()
        .expect("must be refused")
        .to_string()
}

#[test]
fn sigma_and_r_must_be_spd_with_the_right_shape() {
    let ok = diag(&[0.1, 0.1]);
    let msg = err(&diag(&[0.1, -0.1]), &ok, Kle3Settings::default());
    assert!(
        msg.contains("Σ (coverage sigma) is not positive definite"),
        "{msg}"
    );
    let msg = err(&diag(&[0.1]), &ok, Kle3Settings::default());
    assert!(
        msg.contains("Σ (coverage sigma): expected a 2×2 matrix, got 1×1"),
        "{msg}"
    );
    let msg = err(
        &ok,
        &Matrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]),
        Kle3Settings::default(),
    );
    assert!(
        msg.contains("R (exploration weight) is not positive definite"),
        "{msg}"
    );
    let msg = err(&ok, &Matrix::identity(3, 3), Kle3Settings::default());
    assert!(
        msg.contains("R (exploration weight): expected a 2×2 matrix"),
        "{msg}"
    );
}

#[test]
fn settings_out_of_range_name_the_field() {
    let ok = diag(&[0.1, 0.1]);
    for (s, field) in [
        (
            Kle3Settings {
                dt: 0.0,
                ..Default::default()
            },
            "`dt` = 0",
        ),
        (
            Kle3Settings {
                horizon: 0.001,
                ..Default::default()
            },
            "`horizon`",
        ),
        (
            // 0.6 of a step rounds to one: refused all the same (regression).
            Kle3Settings {
                horizon: 0.006,
                ..Default::default()
            },
            "`horizon` = 0.006: expected a finite value ≥ the planning step",
        ),
        (
            Kle3Settings {
                omega: 1.5,
                ..Default::default()
            },
            "`omega` = 1.5",
        ),
        (
            Kle3Settings {
                samples: 0,
                ..Default::default()
            },
            "`samples` = 0",
        ),
        (
            Kle3Settings {
                beta_max: Some(f64::NAN),
                ..Default::default()
            },
            "`beta_max` = NaN",
        ),
        (
            Kle3Settings {
                kl_decay: 1.2,
                ..Default::default()
            },
            "`kl_decay` = 1.2",
        ),
    ] {
        let msg = err(&ok, &ok, s);
        assert!(msg.contains(field), "{msg} should name {field}");
    }
}

#[test]
fn domains_refuse_unknown_components_empty_and_inverted_bounds() {
    let d = Dims::named(["px", "py", "vx", "vy"], ["ax", "ay"]);
    let e = SearchDomain::new(&d, &[("pz", -1.0, 1.0)])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`pz` is not a state or control") && e.contains("did you mean `px`"),
        "{e}"
    );
    assert!(e.contains("px, py, vx, vy, ax, ay"), "{e}");
    let e = SearchDomain::new(&d, &[]).unwrap_err().to_string();
    assert!(e.contains("no components"), "{e}");
    let e = SearchDomain::new(&d, &[("px", 1.0, -1.0)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("bounds of `px` are [1, -1]"), "{e}");
    let e = SearchDomain::new(&d, &[("px", 0.0, f64::INFINITY)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected finite lower < upper"), "{e}");
    let e = SearchDomain::new(&d, &[("px", -1.0, 1.0), ("px", -1.0, 1.0)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`px` appears twice"), "{e}");
    assert!(Bounds::new(Vector::from_vec(vec![1.0]), Vector::from_vec(vec![0.0])).is_err());
}

#[test]
fn wrong_state_length_and_nan_state_are_refused_without_changing_state() {
    let ok = diag(&[0.1, 0.1]);
    let mut ctl = build(&ok, &ok, Kle3Settings::default()).unwrap();
    let mut u = Vector::zeros(2);
    let e = ctl
        .step(0.0, &Vector::zeros(3), &mut bimodal, &mut u)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "x: expected length 4, got 3");
    let e = ctl
        .step(
            0.0,
            &Vector::from_vec(vec![0.0, f64::NAN, 0.0, 0.0]),
            &mut bimodal,
            &mut u,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("x[1] = NaN"), "{e}");
    assert!(ctl
        .step(0.0, &Vector::zeros(4), &mut bimodal, &mut u)
        .is_ok());
}

#[test]
fn invalid_importance_falls_back_to_mu_and_the_next_cycle_proceeds() {
    let ok = diag(&[0.1, 0.1]);
    let mut ctl = build(
        &ok,
        &diag(&[0.05, 0.05]),
        Kle3Settings {
            kl_weight: 20.0,
            ..Default::default()
        },
    )
    .unwrap();
    let x = Vector::from_vec(vec![0.1, 0.0, 0.0, 0.0]);
    let mut u = Vector::zeros(2);
    let mut bad = |s: &[Vector], out: &mut [f64]| {
        bimodal(s, out);
        out[3] = f64::NAN;
    };
    let d = ctl.step(0.0, &x, &mut bad, &mut u).unwrap().clone();
    assert!(
        matches!(
            d.fallback,
            Some(Fallback::InvalidImportance { index: 3, .. })
        ),
        "{:?}",
        d.fallback
    );
    assert_eq!(d.mode, Mode::Equilibrium);
    let mut mu = Vector::zeros(2);
    ctl.policy().control(&x, &mut mu);
    assert_eq!(u, mu, "fallback applies μ(x)");
    let d = ctl.step(0.01, &x, &mut bimodal, &mut u).unwrap();
    assert!(d.fallback.is_none() && d.planned && d.j0.is_finite());
}

/// A plant that returns NaN dynamics away from the origin (a broken model).
#[derive(Clone)]
struct Broken(kle3_core::LinearPlant);
impl Plant for Broken {
    fn dims(&self) -> &Dims {
        self.0.dims()
    }
    fn control_bounds(&self) -> &Bounds {
        self.0.control_bounds()
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        self.0.dynamics(x, u, xdot);
        if x[0] > 0.5 {
            xdot[2] = f64::NAN;
        }
    }
}

#[test]
fn nan_from_the_model_falls_back_to_mu_and_records_why() {
    let plant = double_integrator_2d(4.0);
    let broken = Broken(plant.clone());
    let d = plant.dims().clone();
    let domain = SearchDomain::new(&d, &[("px", -1.0, 1.0), ("py", -1.0, 1.0)]).unwrap();
    let mut ctl = Kle3Controller::new(
        Box::new(broken),
        Box::new(lqr(&plant, 1.0, 1.0)),
        Box::new(quad_cost(4, 2, 0.5, 0.1, 1.0)),
        domain,
        &diag(&[0.1, 0.1]),
        &diag(&[0.1, 0.1]),
        Kle3Settings::default(),
    )
    .unwrap();
    let mut u = Vector::zeros(2);
    // Moving fast to +x: the rollout enters the NaN region.
    let d = ctl
        .step(
            0.0,
            &Vector::from_vec(vec![0.4, 0.0, 2.0, 0.0]),
            &mut bimodal,
            &mut u,
        )
        .unwrap()
        .clone();
    assert_eq!(d.fallback, Some(Fallback::NonFiniteObjective), "{d:?}");
    assert!(u.iter().all(|v| v.is_finite()), "μ(x) applied");
    let d = ctl
        .step(
            0.01,
            &Vector::from_vec(vec![-0.4, 0.0, 0.0, 0.0]),
            &mut bimodal,
            &mut u,
        )
        .unwrap();
    assert!(
        d.fallback.is_none() && d.j0.is_finite(),
        "next cycle proceeds: {d:?}"
    );
}
