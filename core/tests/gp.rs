//! The incremental sparse GP: scikit-learn oracle, incremental = from-scratch, δ limits, pruning,
//! derivatives against finite differences, the GP plant, and bad input.

use kle3_core::gp::{FitSettings, FitStatus, GpPlant, Kernel, Rbf, SparseGp};
use kle3_core::{central_difference, Bounds, Dims, Learner, Matrix, Observed, Plant, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

fn rows(v: &Value) -> Vec<Vector> {
    let r: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    r.into_iter().map(Vector::from_vec).collect()
}

#[test]
fn predictions_match_scikit_learn_with_a_fixed_kernel() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/gp_oracle.json"
    ))
    .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    for case in doc["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let ls: Vec<f64> = serde_json::from_value(case["lengthscales"].clone()).unwrap();
        let s2 = case["signal_variance"].as_f64().unwrap();
        let noise = case["noise_variance"].as_f64().unwrap();
        let (x, y, xt, mean) = (
            rows(&case["x"]),
            rows(&case["y"]),
            rows(&case["x_test"]),
            rows(&case["mean"]),
        );
        let std: Vec<f64> = serde_json::from_value(case["std"].clone()).unwrap();
        let kernel = Rbf::new(Vector::from_vec(ls), s2).unwrap();
        let mut gp = SparseGp::new(kernel, noise, x.len(), y[0].len()).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert_eq!(gp.add(xi, yi).unwrap(), Observed::Added);
        }
        let mut worst: f64 = 0.0;
        for (i, z) in xt.iter().enumerate() {
            let pr = gp.predict(z);
            let em = (&pr.mean - &mean[i]).amax();
            let es = (pr.variance[0].sqrt() - std[i]).abs();
            worst = worst.max(em).max(es);
            assert!(
                em < 1e-8 && es < 1e-8,
                "{name} point {i}: mean {} vs {}, std {} vs {}",
                pr.mean,
                mean[i],
                pr.variance[0].sqrt(),
                std[i]
            );
        }
        // Log marginal likelihood and its gradient (sklearn's θ = (ln s², ln ℓ…); ours (ln ℓ…, ln s², ln σ²)).
        let mut grad = Vector::zeros(gp.kernel().n_params() + 1);
        let lml = gp.log_marginal_likelihood(gp.kernel(), noise, Some(&mut grad));
        let lml_ref = case["log_marginal_likelihood"].as_f64().unwrap();
        assert!(
            (lml - lml_ref).abs() < 1e-8 * lml_ref.abs().max(1.0),
            "{name}: LML {lml} vs {lml_ref}"
        );
        let g_ref: Vec<f64> =
            serde_json::from_value(case["lml_gradient_sklearn_order"].clone()).unwrap();
        let d = g_ref.len() - 1;
        assert!(
            (grad[d] - g_ref[0]).abs() < 1e-7 * g_ref[0].abs().max(1.0),
            "{name}: ∂/∂ln s²"
        );
        for q in 0..d {
            assert!(
                (grad[q] - g_ref[q + 1]).abs() < 1e-7 * g_ref[q + 1].abs().max(1.0),
                "{name}: ∂/∂ln ℓ{q}"
            );
        }
        eprintln!("{name}: worst |Δ| vs scikit-learn {worst:.2e}");
    }
}

fn random_point(rng: &mut ChaCha8Rng, d: usize) -> Vector {
    Vector::from_fn(d, |_, _| rng.random_range(-2.0..2.0))
}

fn from_scratch(gp: &SparseGp) -> (Matrix, Matrix) {
    let z = gp.inputs();
    let m = z.len();
    let mut kn = Matrix::from_fn(m, m, |i, j| gp.kernel().k(&z[i], &z[j]));
    for i in 0..m {
        kn[(i, i)] += gp.noise_variance();
    }
    let inv = kn.cholesky().unwrap().inverse();
    let y = Matrix::from_fn(m, gp.targets()[0].len(), |i, o| gp.targets()[i][o]);
    let alpha = &inv * y;
    (inv, alpha)
}

#[test]
fn incremental_state_equals_a_from_scratch_factorisation_after_10000_updates() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let kernel = Rbf::new(Vector::from_vec(vec![0.7, 1.1, 0.5]), 1.5).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-3, 40, 2).unwrap();
    let (mut added, mut replaced) = (0, 0);
    for _ in 0..10_000 {
        let z = random_point(&mut rng, 3);
        let y = Vector::from_vec(vec![z[0].sin() + z[1], z[2] * z[0]]);
        match gp.add(&z, &y).unwrap() {
            Observed::Added => added += 1,
            Observed::Replaced { .. } => replaced += 1,
            Observed::Discarded => {}
        }
    }
    let (inv, alpha) = from_scratch(&gp);
    let e_inv = (gp.inverse() - &inv).amax() / inv.amax();
    let e_alpha = (gp.alpha() - &alpha).amax() / alpha.amax();
    eprintln!("adds {added}, replaces {replaced}, refactorisations {}, rel err K⁻¹ {e_inv:.2e}, α {e_alpha:.2e}", gp.refactorisations());
    assert_eq!(added, 40);
    assert!(replaced >= 50, "replacements must be exercised: {replaced}");
    assert!(
        e_inv < 1e-9 && e_alpha < 1e-9,
        "K⁻¹ {e_inv:e}, α {e_alpha:e}"
    );
}

#[test]
fn delta_is_the_noise_at_a_stored_point_and_the_signal_far_away() {
    let kernel = Rbf::isotropic(2, 0.5, 2.0).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-4, 20, 1).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        let z = random_point(&mut rng, 2);
        gp.add(&z, &Vector::from_element(1, z[0])).unwrap();
    }
    for z in gp.inputs().to_vec() {
        let d = gp.novelty(&z);
        assert!(
            d <= 1e-4 && d > 0.0,
            "δ at a stored point {d:e} should be ≈ σ² = 1e-4 or below"
        );
    }
    let far = gp.novelty(&Vector::from_vec(vec![50.0, -50.0]));
    assert!((far - 2.0).abs() < 1e-12, "δ far away {far} → s² = 2");
}

#[test]
fn pruning_keeps_the_spread_out_points() {
    // Budget 3 over 1-D points: 0, 1, 2 stored; 0.05 (a near-duplicate of 0) is discarded;
    // 5 (far) replaces the least independent stored point, and the spread grows.
    let kernel = Rbf::isotropic(1, 0.6, 1.0).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-6, 3, 1).unwrap();
    let p = |v: f64| Vector::from_element(1, v);
    for v in [0.0, 1.0, 2.0] {
        assert_eq!(gp.add(&p(v), &p(v)).unwrap(), Observed::Added);
    }
    assert_eq!(gp.add(&p(0.05), &p(0.05)).unwrap(), Observed::Discarded);
    // The middle point 1 is the least independent (between 0 and 2).
    let (i_min, _) = gp.min_stored_delta().unwrap();
    assert_eq!(gp.inputs()[i_min][0], 1.0);
    assert!(matches!(
        gp.add(&p(5.0), &p(5.0)).unwrap(),
        Observed::Replaced { .. }
    ));
    let mut kept: Vec<f64> = gp.inputs().iter().map(|z| z[0]).collect();
    kept.sort_by(f64::total_cmp);
    assert_eq!(kept, vec![0.0, 2.0, 5.0]);
    let rec = gp.dataset().records();
    assert_eq!(rec.len(), 5);
    assert!(!rec[1].kept && rec[1].replaced_by == Some(4) && !rec[3].kept && rec[4].kept);
    let mut csv = Vec::new();
    gp.dataset().write_csv(&mut csv, None, None).unwrap();
    let text = String::from_utf8(csv).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "id,z0,y0,delta,kept,replaced_by"
    );
    assert!(text.lines().nth(2).unwrap().ends_with(",false,4"), "{text}");
}

#[test]
fn smallest_stored_delta_never_falls_when_a_replacement_happens() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let kernel = Rbf::isotropic(2, 0.4, 1.0).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-4, 15, 1).unwrap();
    let mut replacements = 0;
    for _ in 0..3000 {
        let before = gp.min_stored_delta().map(|v| v.1);
        let z = random_point(&mut rng, 2);
        if let Observed::Replaced { .. } = gp.add(&z, &Vector::from_element(1, z[1])).unwrap() {
            replacements += 1;
            let after = gp.min_stored_delta().unwrap().1;
            assert!(
                after >= before.unwrap() - 1e-15,
                "min δ fell from {:e} to {after:e}",
                before.unwrap()
            );
        }
    }
    assert!(replacements > 20, "{replacements}");
}

#[test]
fn mean_jacobian_and_marginal_likelihood_gradient_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let kernel = Rbf::new(Vector::from_vec(vec![0.6, 0.9, 1.4]), 1.2).unwrap();
    let mut gp = SparseGp::new(kernel.clone(), 1e-2, 50, 2).unwrap();
    for _ in 0..50 {
        let z = random_point(&mut rng, 3);
        gp.add(&z, &Vector::from_vec(vec![(z[0] * z[1]).sin(), z[2].cos()]))
            .unwrap();
    }
    let z = Vector::from_vec(vec![0.3, -0.4, 0.9]);
    let mut jac = Matrix::zeros(2, 3);
    gp.mean_jacobian(&z, &mut jac);
    let mut fd = Matrix::zeros(2, 3);
    central_difference(|zz, out| out.copy_from(&gp.predict(zz).mean), &z, &mut fd);
    assert!(
        (&jac - &fd).amax() < 1e-7 * fd.amax().max(1.0),
        "{jac} vs {fd}"
    );
    // LML gradient w.r.t. (ln ℓ…, ln s², ln σ²).
    let mut grad = Vector::zeros(5);
    let f = |theta: &Vector| {
        let mut k = kernel.clone();
        k.set_log_params(&theta.rows(0, 4).clone_owned());
        gp.log_marginal_likelihood(&k, theta[4].exp(), None)
    };
    let mut theta = kernel.log_params();
    theta = Vector::from_iterator(5, theta.iter().copied().chain([(1e-2f64).ln()]));
    gp.log_marginal_likelihood(&kernel, 1e-2, Some(&mut grad));
    let mut fdg = Matrix::zeros(1, 5);
    central_difference(|t, out| out[0] = f(t), &theta, &mut fdg);
    let rel = (&grad - fdg.row(0).transpose()).norm() / grad.norm();
    assert!(rel < 1e-6, "∂LML/∂θ {grad} vs {fdg}: {rel:e}");
}

#[test]
fn fitted_hyperparameters_match_scikit_learns_maximum_likelihood() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/gp_oracle.json"
    ))
    .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let fit = &doc["fit"];
    let (x, y) = (rows(&fit["x"]), rows(&fit["y"]));
    let st = &fit["start"];
    let kernel = Rbf::isotropic(
        1,
        st["lengthscale"].as_f64().unwrap(),
        st["signal_variance"].as_f64().unwrap(),
    )
    .unwrap();
    let mut gp = SparseGp::new(kernel, st["noise_variance"].as_f64().unwrap(), x.len(), 1).unwrap();
    for (xi, yi) in x.iter().zip(&y) {
        gp.add(xi, yi).unwrap();
    }
    let report = gp.fit_hyperparameters(&FitSettings::default());
    let f = &fit["fitted"];
    let (l, s2, n2) = (
        gp.kernel().lengthscales[0],
        gp.kernel().signal_variance,
        gp.noise_variance(),
    );
    eprintln!("{report:?}: ℓ {l} s² {s2} σ² {n2} vs scikit-learn {f}");
    assert_eq!(report.status, FitStatus::Converged);
    let lml_ref = fit["log_marginal_likelihood"].as_f64().unwrap();
    assert!(
        report.final_value >= lml_ref - 1e-6 * lml_ref.abs(),
        "LML {} below scikit-learn's {lml_ref}",
        report.final_value
    );
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(rel(l, f["lengthscale"].as_f64().unwrap()) < 1e-3, "ℓ");
    assert!(rel(s2, f["signal_variance"].as_f64().unwrap()) < 1e-3, "s²");
    assert!(rel(n2, f["noise_variance"].as_f64().unwrap()) < 1e-2, "σ²");
    // The factorisation follows the new hyperparameters.
    let (inv, _) = from_scratch(&gp);
    assert!((gp.inverse() - &inv).amax() / inv.amax() < 1e-9);
}

#[test]
fn gp_plant_recovers_a_linear_system_near_the_data() {
    // ẋ = A x + B u with nx = 2, nu = 1; targets Δx/Δt from exact one-step differences.
    let a = Matrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -0.5]);
    let b = Matrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let kernel = Rbf::isotropic(3, 2.0, 4.0).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-6, 120, 2).unwrap();
    let dt = 1e-3;
    for _ in 0..120 {
        let x = Vector::from_fn(2, |_, _| rng.random_range(-1.0..1.0));
        let u = Vector::from_element(1, rng.random_range(-1.0..1.0));
        let lin = kle3_core::LinearPlant::new(a.clone(), b.clone()).unwrap();
        let mut next = Vector::zeros(2);
        lin.step(&x, &u, dt, &mut next);
        let z = Vector::from_vec(vec![x[0], x[1], u[0]]);
        gp.add(&z, &((next - &x) / dt)).unwrap();
    }
    let plant = GpPlant::new(gp, Dims::named(["p", "v"], ["f"]), Bounds::unbounded(1)).unwrap();
    let (mut fx, mut fu) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
    plant.jacobians(
        &Vector::from_vec(vec![0.1, -0.2]),
        &Vector::from_element(1, 0.1),
        &mut fx,
        &mut fu,
    );
    eprintln!("A ≈ {fx} B ≈ {fu}");
    assert!((&fx - &a).amax() < 0.02, "A {fx}");
    assert!((&fu - &b).amax() < 0.02, "B {fu}");
    // Its Jacobians are those of its dynamics.
    let (mut fx2, mut fu2) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
    kle3_core::central_difference_jacobians(
        &plant,
        &Vector::from_vec(vec![0.1, -0.2]),
        &Vector::from_element(1, 0.1),
        &mut fx2,
        &mut fu2,
    );
    let e = (&fx - &fx2).amax().max((&fu - &fu2).amax());
    assert!(
        e < 1e-6,
        "exact vs central-difference Jacobians of the GP mean: {e:e}"
    );
}

#[test]
fn bad_observations_and_hyperparameters_are_refused() {
    let kernel = Rbf::isotropic(2, 0.5, 1.0).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-3, 10, 1).unwrap();
    gp.add(
        &Vector::from_vec(vec![0.0, 0.0]),
        &Vector::from_element(1, 1.0),
    )
    .unwrap();
    let before = (gp.len(), gp.dataset().len(), gp.inverse().clone_owned());
    let e = gp
        .add(
            &Vector::from_vec(vec![f64::NAN, 0.0]),
            &Vector::from_element(1, 1.0),
        )
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "input z[0] is NaN: observations must be finite"
    );
    let e = gp
        .add(
            &Vector::from_vec(vec![0.0, 0.0]),
            &Vector::from_element(1, f64::INFINITY),
        )
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "output y[0] is inf: observations must be finite"
    );
    let e = gp
        .add(&Vector::from_vec(vec![0.0]), &Vector::from_element(1, 1.0))
        .unwrap_err();
    assert_eq!(e.to_string(), "input z: expected length 2, got 1");
    let e = gp
        .add(&Vector::from_vec(vec![0.0, 1.0]), &Vector::zeros(3))
        .unwrap_err();
    assert_eq!(e.to_string(), "output y: expected length 1, got 3");
    assert_eq!(
        (gp.len(), gp.dataset().len(), gp.inverse().clone_owned()),
        before,
        "data set unchanged"
    );
    assert_eq!(
        Rbf::new(Vector::from_vec(vec![1.0, 0.0]), 1.0)
            .unwrap_err()
            .to_string(),
        "RBF kernel: lengthscales[1] = 0: expected a finite value > 0"
    );
    assert!(Rbf::isotropic(1, 1.0, -1.0)
        .unwrap_err()
        .to_string()
        .contains("signal_variance = -1"));
    let e = SparseGp::new(Rbf::isotropic(1, 1.0, 1.0).unwrap(), 0.0, 5, 1).unwrap_err();
    assert_eq!(
        e.to_string(),
        "sparse GP: noise_variance = 0: expected a finite value > 0"
    );
    assert!(SparseGp::new(Rbf::isotropic(1, 1.0, 1.0).unwrap(), 1e-3, 0, 1).is_err());
}

#[test]
fn an_ill_conditioned_stream_keeps_the_state_as_accurate_as_a_fresh_factorisation() {
    // A long lengthscale and noise at the floor make K_n as ill-conditioned as allowed
    // (cond ~ 1e7). An explicit inverse updated by rank-one terms lost digits here (48
    // re-factorisations in 3000 adds); the Cholesky factor's updates are backward stable, so
    // K⁻¹ and α stay within what a fresh factorisation itself achieves at this conditioning
    // (cond·ε ≈ 1e-9) with no re-factorisation at all. (The check that would catch a damaged
    // factor is tested in sparse_gp.rs.)
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let kernel = Rbf::isotropic(2, 3.0, 1.0).unwrap();
    let mut gp = SparseGp::new(kernel, 1e-9, 30, 1).unwrap();
    assert_eq!(
        gp.noise_variance(),
        kle3_core::gp::NOISE_FLOOR,
        "σ² floored at 1e-6·s²"
    );
    for _ in 0..3000 {
        let z = random_point(&mut rng, 2);
        gp.add(&z, &Vector::from_element(1, z[0] * z[1])).unwrap();
    }
    let (inv, alpha) = from_scratch(&gp);
    let e_inv = (gp.inverse() - &inv).amax() / inv.amax();
    let e_alpha = (gp.alpha() - &alpha).amax() / alpha.amax();
    eprintln!(
        "refactorisations {}, rel err K⁻¹ {e_inv:.2e}, α {e_alpha:.2e}",
        gp.refactorisations()
    );
    assert_eq!(
        gp.refactorisations(),
        0,
        "O(M²) updates are the normal path"
    );
    assert!(e_inv < 1e-8 && e_alpha < 1e-8);
}

#[test]
fn novelty_threshold_keeps_high_rate_near_copies_out_of_the_budget() {
    // A cart sweeping [-1, 1] sampled at 500 Hz: without a threshold the budget first fills with
    // the first 50 samples (all within 0.05 of the start) and near-copies stay stored; with
    // η = 0.05 no two stored inputs are closer than δ = η·s² allows.
    let k = Rbf::new(Vector::from_vec(vec![0.2]), 0.1).unwrap();
    let sweep: Vec<f64> = (0..2000).map(|i| -1.0 + i as f64 * 0.001).collect();
    let spread = |eta: f64| -> (usize, f64) {
        let mut gp = SparseGp::new(k.clone(), 1e-4, 50, 1)
            .unwrap()
            .with_novelty_threshold(eta)
            .unwrap();
        let mut discarded = 0;
        for &x in &sweep[..50] {
            let o = gp
                .observe(
                    &Vector::from_element(1, x),
                    &Vector::from_element(1, x.sin()),
                )
                .unwrap();
            discarded += usize::from(o == Observed::Discarded);
        }
        assert!(eta > 0.0 || discarded == 0);
        for &x in &sweep[50..] {
            gp.observe(
                &Vector::from_element(1, x),
                &Vector::from_element(1, x.sin()),
            )
            .unwrap();
        }
        let mut zs: Vec<f64> = gp.inputs().iter().map(|z| z[0]).collect();
        zs.sort_by(f64::total_cmp);
        let gap = zs.windows(2).map(|w| w[1] - w[0]).fold(f64::MAX, f64::min);
        (gp.len(), gap)
    };
    let (_, without) = spread(0.0);
    let (n, with) = spread(0.05);
    // δ of a point at distance d from its neighbour ≈ 1 − exp(−d²/ℓ²) ≥ 0.05 → d ≳ 0.045.
    assert!(
        with > 0.04,
        "with η = 0.05 the closest stored inputs are {with} apart"
    );
    assert!(without < 0.01, "without: {without}");
    assert!(n < 50, "near-copies are not stored: {n}");
    // Every stored point is novel with respect to the others by more than η·s².
    assert!(SparseGp::new(k.clone(), 1e-4, 50, 1)
        .unwrap()
        .with_novelty_threshold(1.0)
        .is_err());
    assert!(SparseGp::new(k, 1e-4, 50, 1)
        .unwrap()
        .with_novelty_threshold(f64::NAN)
        .is_err());
}
