//! A planning step coarser than the control period (`plan_dt`): windows on the planning grid,
//! the same cycles as without it when plan_dt = dt, and a refused plan_dt that is not a whole
//! multiple of dt; the substep count within its range.

mod common;

use common::{bimodal, controller_with_lqr, double_integrator_2d};
use kle3_core::explore::{Kle3Settings, Mode, SettingsError};
use kle3_core::{Integrator, IntegratorWorkspace, Plant, Vector};

const DT: f64 = 0.02;

/// 1000 control steps (20 s) of the planar double integrator under KL-E3; every cycle's
/// diagnostics as Debug strings, the windows (τ, λ) and the steps that explored.
fn run(plan_dt: Option<f64>) -> (Vec<String>, Vec<(f64, f64)>, usize) {
    let settings = Kle3Settings {
        dt: DT,
        plan_dt,
        horizon: 0.8,
        memory: 1.0,
        samples: 60,
        kl_weight: 20.0,
        lambda0: 0.2,
        lambda_max: 0.2,
        seed: 5,
        ..Default::default()
    };
    let plant = double_integrator_2d(4.0);
    let mut ctl = controller_with_lqr(&plant, &["px", "py"], 0.02, 0.05, 10.0, settings);
    let mut ws = IntegratorWorkspace::new(4);
    let (mut x, mut next, mut u) = (
        Vector::from_vec(vec![0.05, -0.05, 0.0, 0.0]),
        Vector::zeros(4),
        Vector::zeros(2),
    );
    let (mut diags, mut windows, mut explored) = (Vec::new(), Vec::new(), 0);
    for i in 0..1000 {
        let t = i as f64 * DT;
        let d = ctl.step(t, &x, &mut bimodal, &mut u).unwrap().clone();
        if d.planned && d.lambda > 0.0 {
            windows.push((d.tau - t, d.lambda));
        }
        explored += usize::from(d.mode == Mode::Exploring);
        diags.push(format!("{d:?}"));
        Integrator::Rk4.step(&plant, &x, &u, DT, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    (diags, windows, explored)
}

#[test]
fn plan_dt_equal_to_dt_gives_the_same_cycles_as_no_plan_dt() {
    let (a, _, explored) = run(None);
    let (b, _, _) = run(Some(DT));
    assert!(explored > 50, "explored {explored} steps");
    assert_eq!(a, b);
}

#[test]
fn a_coarser_planning_step_plans_windows_on_its_grid_and_explores() {
    let plan_dt = 3.0 * DT;
    let (_, windows, explored) = run(Some(plan_dt));
    assert!(
        windows.len() > 5 && explored > 50,
        "{} windows, {explored} steps",
        windows.len()
    );
    for (offset, lambda) in windows {
        for (what, v) in [("τ − t", offset), ("λ", lambda)] {
            let k = v / plan_dt;
            assert!(
                (k - k.round()).abs() < 1e-9,
                "{what} = {v}: not a multiple of {plan_dt}"
            );
        }
    }
}

#[test]
fn a_plan_dt_that_is_not_a_whole_multiple_of_dt_is_refused() {
    for bad in [0.03, 0.01, -0.04, f64::NAN] {
        let s = Kle3Settings {
            dt: DT,
            plan_dt: Some(bad),
            ..Default::default()
        };
        let e: SettingsError = s.validate().expect_err("refused");
        assert_eq!(e.field, "plan_dt", "{bad}: {e:?}");
    }
}

#[test]
fn a_substep_count_outside_1_to_1000_is_refused() {
    for bad in [0, 1001] {
        let s = Kle3Settings {
            substeps: Some(bad),
            ..Default::default()
        };
        let e: SettingsError = s.validate().expect_err("refused");
        assert_eq!(e.field, "substeps", "{bad}: {e:?}");
        assert_eq!(e.value, bad.to_string());
    }
    for good in [None, Some(1), Some(1000)] {
        let s = Kle3Settings {
            substeps: good,
            ..Default::default()
        };
        s.validate().unwrap();
    }
}

#[test]
fn a_thread_count_outside_1_to_64_is_refused() {
    for bad in [0, 65] {
        let s = Kle3Settings {
            threads: bad,
            ..Default::default()
        };
        let e: SettingsError = s.validate().expect_err("refused");
        assert_eq!(e.field, "threads", "{bad}: {e:?}");
        assert_eq!(e.expected, "an integer from 1 to 64");
    }
    for good in [1, 2, 64] {
        let s = Kle3Settings {
            threads: good,
            ..Default::default()
        };
        s.validate().unwrap();
    }
}

#[test]
fn a_model_asking_for_more_than_1000_substeps_is_refused_unless_the_settings_override() {
    let mut plant = common::TwoPendulums::new(10.0);
    plant.substeps = 5000;
    let build = |s: Kle3Settings| {
        let d = plant.dims().clone();
        let dom = kle3_core::explore::SearchDomain::new(&d, &[("q1", -1.0, 1.0)]).unwrap();
        kle3_core::explore::Kle3Controller::new(
            Box::new(plant.clone()),
            Box::new(common::lqr(&plant, 1.0, 1.0)),
            Box::new(common::quad_cost(4, 2, 0.5, 0.1, 1.0)),
            dom,
            &kle3_core::Matrix::identity(1, 1),
            &kle3_core::Matrix::identity(2, 2),
            s,
        )
    };
    let e = build(Kle3Settings::default()).err().expect("refused");
    let msg = e.to_string();
    assert!(msg.contains("substeps") && msg.contains("5000"), "{msg}");
    let ok = build(Kle3Settings {
        substeps: Some(2),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(ok.substeps(), 2);
}
