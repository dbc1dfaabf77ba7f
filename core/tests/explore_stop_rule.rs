//! Exploration that ends by itself: a stop rule (a time, or the importance falling below a
//! threshold) ends exploration for good, and μ then brings V back down.

mod common;

use common::{bimodal, controller_with_lqr, double_integrator_2d};
use kle3_core::explore::{Fallback, Kle3Settings, Mode};
use kle3_core::{Integrator, IntegratorWorkspace, Vector};

/// Runs 2000 steps (40 s) of the planar double integrator under KL-E3 with `settings`, the
/// importance scaled by `scale(t)`. Returns (time of the last exploring step, V at the end,
/// V's peak, when the controller says it stopped).
fn run(settings: Kle3Settings, scale: &dyn Fn(f64) -> f64) -> (f64, f64, f64, Option<f64>) {
    let plant = double_integrator_2d(4.0);
    let mut ctl = controller_with_lqr(&plant, &["px", "py"], 0.02, 0.05, 10.0, settings);
    let mut ws = IntegratorWorkspace::new(4);
    let (mut x, mut next, mut u) = (
        Vector::from_vec(vec![0.05, -0.05, 0.0, 0.0]),
        Vector::zeros(4),
        Vector::zeros(2),
    );
    let (mut last_explore, mut v_peak) = (f64::NAN, 0.0f64);
    for i in 0..2000 {
        let t = i as f64 * 0.02;
        let s = scale(t);
        let mut imp = |samples: &[Vector], out: &mut [f64]| {
            bimodal(samples, out);
            out.iter_mut().for_each(|o| *o *= s);
        };
        let d = ctl.step(t, &x, &mut imp, &mut u).unwrap().clone();
        if d.mode == Mode::Exploring {
            last_explore = t;
        }
        if ctl.stopped_at().is_some() && d.planned {
            assert_eq!(d.fallback, Some(Fallback::Stopped));
            assert_eq!(d.lambda, 0.0);
        }
        let v = ctl.policy().lyapunov().unwrap().value(&x);
        v_peak = v_peak.max(v);
        Integrator::Rk4.step(&plant, &x, &u, 0.02, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    let v_end = ctl.policy().lyapunov().unwrap().value(&x);
    (last_explore, v_end, v_peak, ctl.stopped_at())
}

fn settings() -> Kle3Settings {
    Kle3Settings {
        dt: 0.02,
        horizon: 0.6,
        memory: 2.0,
        samples: 100,
        kl_weight: 20.0,
        lambda0: 0.1,
        lambda_max: 0.1,
        seed: 3,
        ..Default::default()
    }
}

#[test]
fn without_a_stop_rule_exploration_goes_on_to_the_end() {
    let (last, _, _, stopped) = run(settings(), &|_| 1.0);
    assert!(stopped.is_none());
    assert!(last > 35.0, "explored until {last}");
}

#[test]
fn stop_after_ends_exploration_and_v_returns() {
    let s = Kle3Settings {
        stop_after: Some(20.0),
        ..settings()
    };
    let (last, v_end, v_peak, stopped) = run(s, &|_| 1.0);
    assert!(
        stopped.is_some_and(|t| (19.99..21.0).contains(&t)),
        "{stopped:?}"
    );
    assert!(last < 21.0, "a window committed before 20 s ends by {last}");
    // 20 s on the LQR (closed-loop rates ~1/s) leave V far below its peak.
    assert!(v_end < 1e-6 * v_peak, "V {v_end} vs peak {v_peak}");
}

#[test]
fn stop_importance_ends_exploration_when_nothing_is_left_to_learn() {
    // The importance fades to 1 % of itself after 15 s: below the threshold 0.05 everywhere.
    let s = Kle3Settings {
        stop_importance: Some(0.05),
        ..settings()
    };
    let (last, _, _, stopped) = run(s, &|t| if t < 15.0 { 1.0 } else { 0.01 });
    let at = stopped.expect("the rule fired");
    assert!((15.0..16.0).contains(&at), "stopped at {at}");
    assert!(last < at + 0.2, "explored until {last}");
}

#[test]
fn state_limits_keep_every_window_inside_when_the_model_is_the_world() {
    // The bimodal target has its modes at |p| ≈ 0.5; windows may not take px past ±0.3. With
    // the planning model equal to the world the refusal is exact: px stays inside at every
    // step, while without the limit it goes well past.
    let reach = |limits: &[(usize, f64, f64)]| {
        let plant = double_integrator_2d(4.0);
        let mut ctl = controller_with_lqr(&plant, &["px", "py"], 0.02, 0.05, 10.0, settings());
        ctl.set_state_limits(limits).unwrap();
        let mut ws = IntegratorWorkspace::new(4);
        let (mut x, mut next, mut u) = (
            Vector::from_vec(vec![0.05, -0.05, 0.0, 0.0]),
            Vector::zeros(4),
            Vector::zeros(2),
        );
        let mut max_px = 0.0f64;
        for i in 0..1000 {
            ctl.step(i as f64 * 0.02, &x, &mut bimodal, &mut u).unwrap();
            Integrator::Rk4.step(&plant, &x, &u, 0.02, &mut ws, &mut next);
            std::mem::swap(&mut x, &mut next);
            max_px = max_px.max(x[0].abs());
        }
        (max_px, ctl.windows_refused_by_limits())
    };
    let (free, refused_free) = reach(&[]);
    let (limited, refused) = reach(&[(0, -0.3, 0.3)]);
    assert!(free > 0.4, "without limits px reaches {free}");
    assert!(limited <= 0.3, "with limits px reaches {limited}");
    assert_eq!(refused_free, 0);
    assert!(refused > 0);
    let plant = double_integrator_2d(4.0);
    let mut ctl = controller_with_lqr(&plant, &["px", "py"], 0.02, 0.05, 10.0, settings());
    assert!(ctl.set_state_limits(&[(4, -1.0, 1.0)]).is_err());
    assert!(ctl.set_state_limits(&[(0, 1.0, -1.0)]).is_err());
}
