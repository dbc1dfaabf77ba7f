//! Rigid-body algorithms: Pinocchio oracle, self-consistency on random trees, exact Jacobians,
//! the URDF cart double pendulum against the closed form, energy.

use kle3_core::{
    central_difference_jacobians, Integrator, IntegratorWorkspace, Matrix, Plant, Vector,
};
use kle3_robots::spatial::{rpy, Inertia};
use kle3_robots::{
    aba, crba, load_urdf, rnea, urdf_dir, CartDoublePendulum, Data, JointKind, Model, ModelBuilder,
    RigidBodyPlant,
};
use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt();
    let n: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    d / n.max(1.0)
}

#[test]
fn mass_matrix_bias_and_aba_match_pinocchio() {
    let text = std::fs::read_to_string(root().join("robots/tests/fixtures/pinocchio_oracle.json"))
        .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    for (name, r) in doc["robots"].as_object().unwrap() {
        if r.get("joint_names").is_none() {
            continue; // the free-flyer case has its own test
        }
        let model = load_urdf(&root().join(r["urdf"].as_str().unwrap())).unwrap();
        let names: Vec<String> = serde_json::from_value(r["joint_names"].clone()).unwrap();
        assert_eq!(model.nq(), names.len(), "{name}: dof");
        // perm[k] = our index of Pinocchio's k-th joint.
        let perm: Vec<usize> = names
            .iter()
            .map(|n| {
                model
                    .joint_index(n)
                    .unwrap_or_else(|| panic!("{name}: joint {n}"))
            })
            .collect();
        let n = model.nq();
        let mut data = Data::<f64>::new(&model);
        let mut worst: f64 = 0.0;
        for st in r["states"].as_array().unwrap() {
            let get = |k: &str| -> Vec<f64> { serde_json::from_value(st[k].clone()).unwrap() };
            let (qp, vp, tp) = (get("q"), get("v"), get("tau"));
            let (mut q, mut v, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for k in 0..n {
                q[perm[k]] = qp[k];
                v[perm[k]] = vp[k];
                tau[perm[k]] = tp[k];
            }
            crba(&model, &mut data, &q);
            let m_ref: Vec<Vec<f64>> = serde_json::from_value(st["M"].clone()).unwrap();
            let m_ours: Vec<f64> = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| data.m[(perm[i], perm[j])])
                .collect();
            let m_flat: Vec<f64> = m_ref.iter().flatten().copied().collect();
            let e_m = rel(&m_ours, &m_flat);
            rnea(&model, &mut data, &q, &v, &vec![0.0; n], None);
            let nle: Vec<f64> = (0..n).map(|k| data.out[perm[k]]).collect();
            let e_n = rel(&nle, &get("nle"));
            aba(&model, &mut data, &q, &v, &tau, None);
            let acc: Vec<f64> = (0..n).map(|k| data.out[perm[k]]).collect();
            let e_a = rel(&acc, &get("aba"));
            worst = worst.max(e_m).max(e_n).max(e_a);
            assert!(
                e_m < 1e-9 && e_n < 1e-9 && e_a < 1e-9,
                "{name}: M {e_m:e}, nle {e_n:e}, aba {e_a:e}"
            );
        }
        eprintln!("{name} ({n} dof): worst relative error vs Pinocchio {worst:.2e}");
    }
}

/// A random tree with mixed joint types, offsets, rotations and non-unit axes.
fn random_tree(rng: &mut ChaCha8Rng, n: usize) -> Model {
    let mut b = ModelBuilder::new("random");
    let mut r = |lo: f64, hi: f64| rng.random_range(lo..hi);
    for i in 0..n {
        let parent = if i == 0 {
            None
        } else {
            Some((r(0.0, 1.0) * i as f64) as usize)
        };
        let mut axis = Vector3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)) * r(0.5, 3.0);
        // Half the joints about or along ±e_k, and half of all without a rotation in X_tree:
        // the shapes the algorithms take shortcuts for (`Data::s_axis`, `Data::rot_shape`).
        if r(0.0, 1.0) < 0.5 {
            axis = Vector3::zeros();
            axis[(r(0.0, 3.0) as usize).min(2)] = if r(0.0, 1.0) < 0.5 { 1.0 } else { -1.0 };
        }
        let kind = if r(0.0, 1.0) < 0.3 {
            JointKind::Prismatic(axis)
        } else {
            JointKind::Revolute(axis)
        };
        let mut rot = rpy(r(-3.0, 3.0), r(-1.5, 1.5), r(-3.0, 3.0));
        if r(0.0, 1.0) < 0.5 {
            rot = Matrix3::identity();
        }
        let p = Vector3::new(r(-0.5, 0.5), r(-0.5, 0.5), r(-0.5, 0.5));
        let l = Matrix3::new(
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
            r(-1.0, 1.0),
        );
        let inertia = Inertia {
            mass: r(0.2, 3.0),
            com: Vector3::new(r(-0.3, 0.3), r(-0.3, 0.3), r(-0.3, 0.3)),
            inertia_com: l * l.transpose() * 0.1 + Matrix3::identity() * 0.01,
        };
        b.body(&format!("j{i}"), parent, kind, (rot, p), inertia);
    }
    b.build()
}

#[test]
fn aba_inverts_rnea_and_crba_agrees_with_rnea_on_random_trees() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut shapes_seen, mut axes_seen) = (std::collections::BTreeSet::new(), 0);
    let mut paths_seen = [0usize; 2];
    for trial in 0..40 {
        let n = 1 + trial % 9;
        let mut model = random_tree(&mut rng, n);
        for b in &mut model.bodies {
            b.armature = if trial % 2 == 0 { 0.05 } else { 0.0 };
        }
        let mut d = Data::<f64>::new(&model);
        shapes_seen.extend(d.rot_shape.iter().copied());
        axes_seen += d.s_axis.iter().filter(|a| a.is_some()).count();
        // Columns of both CRBA loops: a path through general rotations only, and one not.
        for (b, &plain) in model.bodies.iter().zip(&d.plain_path) {
            if b.parent.is_some() {
                paths_seen[usize::from(plain)] += 1;
            }
        }
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let v: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        rnea(&model, &mut d, &q, &v, &a, None);
        let tau: Vec<f64> = d.out.iter().copied().collect();
        aba(&model, &mut d, &q, &v, &tau, None);
        let a2: Vec<f64> = d.out.iter().copied().collect();
        // The rotation-shape shortcuts give ABA the dense transforms' numbers, bit for bit
        // (the shipped runs' worlds are ABA: they must not change).
        let mut dense = Data::<f64>::new(&model);
        dense.rot_shape.fill(kle3_robots::spatial::ROT_GENERAL);
        aba(&model, &mut dense, &q, &v, &tau, None);
        assert_eq!(dense.out, d.out, "trial {trial}: shaped ABA vs dense");
        assert!(
            rel(&a2, &a) < 1e-10,
            "trial {trial}: ABA(RNEA(a)) = {a2:?} vs {a:?}"
        );
        // M's columns from RNEA: τ(q, 0, e_i) − τ(q, 0, 0).
        crba(&model, &mut d, &q);
        let m = d.m.clone();
        rnea(&model, &mut d, &q, &vec![0.0; n], &vec![0.0; n], None);
        let g: Vec<f64> = d.out.iter().copied().collect();
        let mut m_rnea = DMatrix::zeros(n, n);
        for i in 0..n {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            rnea(&model, &mut d, &q, &vec![0.0; n], &e, None);
            for k in 0..n {
                m_rnea[(k, i)] = d.out[k] - g[k];
            }
        }
        assert!(
            (&m - &m_rnea).amax() < 1e-10 * m.amax(),
            "trial {trial}: CRBA vs RNEA"
        );
        assert!(
            (&m - m.transpose()).amax() < 1e-12 * m.amax(),
            "M symmetric"
        );
        assert!(m.clone().cholesky().is_some(), "M positive definite");
        // External forces: ABA and RNEA agree with them too.
        let fe: Vec<nalgebra::Vector6<f64>> = (0..n)
            .map(|_| nalgebra::Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0)))
            .collect();
        rnea(&model, &mut d, &q, &v, &a, Some(&fe));
        let tau_e: Vec<f64> = d.out.iter().copied().collect();
        aba(&model, &mut d, &q, &v, &tau_e, Some(&fe));
        assert!(rel(d.out.as_slice(), &a) < 1e-10, "with external forces");
    }
    // Every rotation shape (about e_0, e_1, e_2, general, identity) and unit axes occurred.
    assert_eq!(shapes_seen.len(), 5, "{shapes_seen:?}");
    assert!(axes_seen > 20, "{axes_seen}");
    assert!(paths_seen.iter().all(|&c| c > 10), "{paths_seen:?}");
}

#[test]
fn plant_jacobians_are_exact_against_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for n in [1, 3, 6] {
        let mut model = random_tree(&mut rng, n);
        for b in &mut model.bodies {
            b.damping = 0.3;
            b.stiffness = 0.7;
        }
        let act: Vec<(usize, f64, [f64; 2])> =
            (0..n).step_by(2).map(|i| (i, 2.0, [-10.0, 10.0])).collect();
        let plant = RigidBodyPlant::new(model, &act);
        let x = Vector::from_fn(2 * n, |_, _| rng.random_range(-1.0..1.0));
        let u = Vector::from_fn(act.len(), |_, _| rng.random_range(-1.0..1.0));
        let (mut fx, mut fu) = (Matrix::zeros(2 * n, 2 * n), Matrix::zeros(2 * n, act.len()));
        let (mut fx2, mut fu2) = (fx.clone(), fu.clone());
        plant.jacobians(&x, &u, &mut fx, &mut fu);
        central_difference_jacobians(&plant, &x, &u, &mut fx2, &mut fu2);
        let scale = fx2.amax().max(1.0);
        assert!(
            (&fx - &fx2).amax() < 1e-7 * scale,
            "n = {n}: f_x {fx} vs {fx2}"
        );
        assert!(
            (&fu - &fu2).amax() < 1e-7 * fu2.amax().max(1.0),
            "n = {n}: f_u"
        );
        // Given ẋ = f(x, u) by ABA (as the planner's adjoint passes it), the same Jacobians to
        // rounding (`jacobians` forms q̈ in its own sweep, by M's factor instead of ABA).
        let mut xdot = Vector::zeros(2 * n);
        plant.dynamics(&x, &u, &mut xdot);
        let (mut fx3, mut fu3) = (Matrix::zeros(2 * n, 2 * n), Matrix::zeros(2 * n, act.len()));
        plant.jacobians_with_derivative(&x, &u, &xdot, &mut fx3, &mut fu3);
        assert!(
            (&fx3 - &fx).amax() < 1e-12 * scale && (&fu3 - &fu).amax() < 1e-12 * scale,
            "n = {n}: with the derivative given: {fx3} vs {fx}"
        );
    }
}

fn urdf_cdp() -> RigidBodyPlant {
    let d = urdf_dir();
    RigidBodyPlant::from_files(
        &d.join("cart_double_pendulum.urdf"),
        Some(&d.join("cart_double_pendulum.toml")),
    )
    .unwrap()
}

#[test]
fn urdf_cart_double_pendulum_matches_the_closed_form_model() {
    let urdf = urdf_cdp();
    assert_eq!(
        urdf.dims().state_names,
        vec![
            "cart_slider",
            "pole1_hinge",
            "pole2_hinge",
            "cart_slider_dot",
            "pole1_hinge_dot",
            "pole2_hinge_dot"
        ]
    );
    assert_eq!(urdf.dims().control_names, vec!["cart_slider_effort"]);
    assert_eq!(urdf.control_bounds().upper[0], 100.0);
    let cf = CartDoublePendulum::new(Default::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..20 {
        let x_abs = Vector::from_fn(6, |_, _| rng.random_range(-1.5..1.5));
        let u = Vector::from_element(1, rng.random_range(-20.0..20.0));
        // absolute angles → URDF's relative second joint
        let mut x_rel = x_abs.clone();
        x_rel[2] = x_abs[2] - x_abs[1];
        x_rel[5] = x_abs[5] - x_abs[4];
        let (mut f_abs, mut f_rel) = (Vector::zeros(6), Vector::zeros(6));
        cf.dynamics(&x_abs, &u, &mut f_abs);
        urdf.dynamics(&x_rel, &u, &mut f_rel);
        let qdd = [f_rel[3], f_rel[4], f_rel[4] + f_rel[5]];
        for k in 0..3 {
            assert!(
                (qdd[k] - f_abs[3 + k]).abs() < 1e-9 * f_abs[3 + k].abs().max(1.0),
                "q̈{k}: {} vs {}",
                qdd[k],
                f_abs[3 + k]
            );
        }
    }
}

#[test]
fn urdf_cart_double_pendulum_conserves_energy_under_rk4() {
    let urdf = urdf_cdp();
    let cf = CartDoublePendulum::new(Default::default()).unwrap();
    // Energy from the closed form (the same physics) on the absolute-angle state.
    let energy = |x: &Vector| {
        let mut a = x.clone();
        a[2] = x[1] + x[2];
        a[5] = x[4] + x[5];
        cf.energy(&a)
    };
    let mut x = Vector::from_vec(vec![0.0, 0.8, -1.4, 0.5, 1.0, -3.0]);
    let (u, mut next) = (Vector::zeros(1), Vector::zeros(6));
    let mut ws = IntegratorWorkspace::new(6);
    let e0 = energy(&x);
    let mut drift: f64 = 0.0;
    for _ in 0..5000 {
        Integrator::Rk4.step(&urdf, &x, &u, 0.002, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
        drift = drift.max((energy(&x) - e0).abs());
    }
    // Stated bound: relative drift below 1e-5 over 10 s at 500 Hz (RK4 error only).
    assert!(drift / e0.abs() < 1e-5, "energy drift {drift:e} of {e0}");
}

#[test]
fn half_cheetah_mass_matrix_bias_and_passive_forces_match_mujoco() {
    let text =
        std::fs::read_to_string(root().join("robots/tests/fixtures/mujoco_half_cheetah.json"))
            .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let d = urdf_dir();
    let plant = RigidBodyPlant::from_files(
        &d.join("half_cheetah.urdf"),
        Some(&d.join("half_cheetah.toml")),
    )
    .unwrap();
    let model = plant.model();
    let names: Vec<String> = serde_json::from_value(doc["joint_names"].clone()).unwrap();
    assert_eq!(model.joint_names(), names, "MuJoCo's joint order");
    assert!(
        (model.moving_mass() - 14.0).abs() < 1e-9,
        "total mass {}",
        model.moving_mass()
    );
    assert_eq!(plant.dims().nu, 6);
    assert_eq!(plant.actuation()[(3, 0)], 120.0, "bthigh gear");
    let n = model.nq();
    let mut data = Data::<f64>::new(model);
    let mut worst: f64 = 0.0;
    for st in doc["states"].as_array().unwrap() {
        let get = |k: &str| -> Vec<f64> { serde_json::from_value(st[k].clone()).unwrap() };
        let (q, v) = (get("q"), get("v"));
        crba(model, &mut data, &q);
        let m_ref: Vec<f64> = serde_json::from_value::<Vec<Vec<f64>>>(st["M"].clone())
            .unwrap()
            .concat();
        let m_ours: Vec<f64> = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| data.m[(i, j)])
            .collect();
        let e_m = rel(&m_ours, &m_ref);
        rnea(model, &mut data, &q, &v, &vec![0.0; n], None);
        let e_b = rel(data.out.as_slice(), &get("bias"));
        let passive: Vec<f64> = (0..n)
            .map(|i| -model.bodies[i].damping * v[i] - model.bodies[i].stiffness * q[i])
            .collect();
        let e_p = rel(&passive, &get("passive"));
        worst = worst.max(e_m).max(e_b).max(e_p);
        assert!(
            e_m < 1e-6 && e_b < 1e-6 && e_p < 1e-12,
            "M {e_m:e}, bias {e_b:e}, passive {e_p:e}"
        );
    }
    eprintln!("half-cheetah vs MuJoCo: worst relative error {worst:.2e}");
}

#[test]
fn quadrotor_body_accelerations_match_pinocchio_free_flyer() {
    let text = std::fs::read_to_string(root().join("robots/tests/fixtures/pinocchio_oracle.json"))
        .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let d = urdf_dir();
    let quad =
        kle3_robots::Quadrotor::from_files(&d.join("quadrotor.urdf"), &d.join("quadrotor.toml"))
            .unwrap();
    let v3 = |v: &Value| -> Vector3<f64> {
        Vector3::from_vec(serde_json::from_value(v.clone()).unwrap())
    };
    let mut worst: f64 = 0.0;
    for st in doc["robots"]["quadrotor_free_flyer"]["states"]
        .as_array()
        .unwrap()
    {
        let qv: Vec<f64> = serde_json::from_value(st["quat_xyzw"].clone()).unwrap();
        let rot = *nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            qv[3], qv[0], qv[1], qv[2],
        ))
        .to_rotation_matrix()
        .matrix();
        let (wdot, vdot) = quad.accelerations(
            &rot,
            &v3(&st["w"]),
            &v3(&st["v"]),
            &v3(&st["torque"]),
            &v3(&st["force"]),
        );
        let e = (wdot - v3(&st["wdot"]))
            .amax()
            .max((vdot - v3(&st["vdot"])).amax());
        worst = worst.max(e);
        assert!(e < 1e-9, "accelerations differ by {e:e}");
    }
    eprintln!("quadrotor vs Pinocchio free-flyer: worst {worst:.2e}");
}

#[test]
fn frame_jacobian_matches_differentiated_forward_kinematics() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let model = random_tree(&mut rng, 6);
    let q: Vec<f64> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let qd: Vec<f64> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let h = 1e-6;
    let shifted = |s: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + s * b).collect() };
    let (fp, fm) = (
        kle3_robots::kinematics::forward_kinematics(&model, &shifted(h)),
        kle3_robots::kinematics::forward_kinematics(&model, &shifted(-h)),
    );
    let f0 = kle3_robots::kinematics::forward_kinematics(&model, &q);
    for body in 0..6 {
        let jac = kle3_robots::kinematics::frame_jacobian(&model, &q, body);
        let twist = &jac * nalgebra::DVector::from_vec(qd.clone());
        let (r, _) = f0[body];
        let rdot = (fp[body].0 - fm[body].0) / (2.0 * h);
        let pdot = (fp[body].1 - fm[body].1) / (2.0 * h);
        let w_hat = r.transpose() * rdot; // body-frame ω̂
        let w = Vector3::new(w_hat[(2, 1)], w_hat[(0, 2)], w_hat[(1, 0)]);
        let v = r.transpose() * pdot;
        for i in 0..3 {
            assert!(
                (twist[i] - w[i]).abs() < 1e-7,
                "body {body}: ω {twist} vs {w}"
            );
            assert!(
                (twist[3 + i] - v[i]).abs() < 1e-7,
                "body {body}: v {twist} vs {v}"
            );
        }
    }
}

#[test]
fn a_floating_root_falls_freely_and_conserves_angular_momentum() {
    let text = std::fs::read_to_string(urdf_dir().join("quadrotor.urdf")).unwrap();
    let model = kle3_robots::parse_urdf_floating(&text, "quadrotor.urdf").unwrap();
    assert_eq!(
        model.joint_names(),
        vec![
            "root_x",
            "root_y",
            "root_z",
            "root_yaw",
            "root_pitch",
            "root_roll"
        ]
    );
    assert!((model.moving_mass() - 0.6).abs() < 1e-12);
    let mut d = Data::<f64>::new(&model);
    // At rest in any attitude: free fall, no rotation.
    aba(
        &model,
        &mut d,
        &[0.3, -0.2, 1.0, 0.4, -0.3, 0.2],
        &[0.0; 6],
        &[0.0; 6],
        None,
    );
    let expect = [0.0, 0.0, -9.81, 0.0, 0.0, 0.0];
    for (i, e) in expect.iter().enumerate() {
        assert!((d.out[i] - e).abs() < 1e-12, "q̈ = {}", d.out);
    }
    // Tumbling: the world-frame angular momentum R J ω about the centre of mass is constant.
    let plant = RigidBodyPlant::new(model.clone(), &[]);
    let j = Matrix3::from_diagonal(&Vector3::new(0.04, 0.0375, 0.0675));
    let momentum = |x: &Vector| {
        let q: Vec<f64> = x.iter().take(6).copied().collect();
        let fk = kle3_robots::kinematics::forward_kinematics(&model, &q);
        let twist = kle3_robots::kinematics::frame_jacobian(&model, &q, 5) * x.rows(6, 6);
        let w = Vector3::new(twist[0], twist[1], twist[2]);
        fk[5].0 * (j * w)
    };
    let mut x = Vector::from_vec(vec![
        0.0, 0.0, 1.0, 0.1, 0.2, -0.1, 0.0, 0.0, 0.0, 1.0, -0.5, 2.0,
    ]);
    let l0 = momentum(&x);
    let (u, mut next) = (Vector::zeros(0), Vector::zeros(12));
    let mut ws = kle3_core::IntegratorWorkspace::new(12);
    for _ in 0..1000 {
        Integrator::Rk4.step(&plant, &x, &u, 0.001, &mut ws, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    assert!(
        x[4].abs() < 1.4,
        "stays away from the Euler singularity: pitch {}",
        x[4]
    );
    let l1 = momentum(&x);
    assert!(
        (l1 - l0).norm() < 1e-6 * l0.norm(),
        "angular momentum {l0} → {l1}"
    );
    assert!(
        (x[2] - (1.0 - 0.5 * 9.81)).abs() < 1e-9,
        "free fall of the centre of mass: z = {}",
        x[2]
    );
}

#[test]
fn floating_base_from_a_robot_config() {
    let dir = std::env::temp_dir().join(format!("kle3-float-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("robot.toml"), "floating_base = true\n").unwrap();
    let plant = RigidBodyPlant::from_files(
        &urdf_dir().join("quadrotor.urdf"),
        Some(&dir.join("robot.toml")),
    )
    .unwrap();
    assert_eq!(plant.model().nq(), 6);
    assert_eq!(plant.dims().state_names[3], "root_yaw");
    std::fs::remove_dir_all(&dir).ok();
}

/// ∂τ/∂q and ∂τ/∂q̇ of RNEA by dual numbers, one pass per direction (the reference).
fn dual_rnea_derivatives(
    model: &Model,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>) {
    use num_dual::Dual64;
    let n = model.nq();
    let mut d = Data::<Dual64>::new(model);
    let (mut dq, mut dv) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
    for k in 0..2 * n {
        let seed = |x: &[f64], at: Option<usize>| -> Vec<Dual64> {
            x.iter()
                .enumerate()
                .map(|(i, &xi)| Dual64::new(xi, if Some(i) == at { 1.0 } else { 0.0 }))
                .collect()
        };
        let qd = seed(q, (k < n).then_some(k));
        let vd = seed(v, (k >= n).then(|| k - n));
        let ad = seed(a, None);
        rnea(model, &mut d, &qd, &vd, &ad, None);
        for i in 0..n {
            if k < n {
                dq[(i, k)] = d.out[i].eps;
            } else {
                dv[(i, k - n)] = d.out[i].eps;
            }
        }
    }
    (dq, dv)
}

#[test]
fn analytical_rnea_derivatives_equal_the_dual_number_ones() {
    // Random branching trees (mixed joints, offsets, non-unit axes) and the shipped robots, at
    // random states: the analytical ∂τ/∂(q, q̇) equal the dual-number ones to rounding.
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut models: Vec<Model> = [1, 2, 5, 9, 12]
        .iter()
        .map(|&n| random_tree(&mut rng, n))
        .collect();
    models.push(load_urdf(&urdf_dir().join("half_cheetah.urdf")).unwrap());
    models.push(load_urdf(&root().join("robots/tests/fixtures/urdf/panda.urdf")).unwrap());
    for (k, m) in models.iter_mut().enumerate() {
        if k % 2 == 1 {
            m.bodies.iter_mut().for_each(|b| b.armature = 0.03);
        }
    }
    for model in &models {
        let n = model.nq();
        let mut data = Data::<f64>::new(model);
        let mut ws = kle3_robots::RneaDerivativesData::new(model);
        for _ in 0..5 {
            let mut r = || -> Vec<f64> { (0..n).map(|_| rng.random_range(-1.5..1.5)).collect() };
            let (q, v, a) = (r(), r(), r());
            kle3_robots::rnea_derivatives(model, &mut data, &mut ws, &q, &v, &a);
            let (dq, dv) = (ws.dtau_dq.clone(), ws.dtau_dv.clone());
            let (rq, rv) = dual_rnea_derivatives(model, &q, &v, &a);
            let scale = rq.amax().max(rv.amax()).max(1.0);
            assert!(
                (&dq - &rq).amax() < 1e-11 * scale,
                "{}: ∂τ/∂q {dq} vs {rq}",
                model.name
            );
            assert!(
                (&dv - &rv).amax() < 1e-11 * scale,
                "{}: ∂τ/∂q̇ {dv} vs {rv}",
                model.name
            );
            // RNEA's τ is left in data.out.
            let mut d2 = Data::<f64>::new(model);
            rnea(model, &mut d2, &q, &v, &a, None);
            assert!((&data.out - &d2.out).amax() < 1e-12 * scale);
            // The fused forward sweep: τ = RNEA(q, q̇, q̈) gives back q̈ (as ABA inverts RNEA) and
            // the same derivatives.
            let tau: Vec<f64> = d2.out.iter().copied().collect();
            let mut d3 = Data::<f64>::new(model);
            let mut ws3 = kle3_robots::RneaDerivativesData::new(model);
            assert!(kle3_robots::rnea_derivatives::aba_derivatives(
                model, &mut d3, &mut ws3, &q, &v, &tau
            ));
            assert!(
                rel(d3.out.as_slice(), &a) < 1e-10,
                "{}: q̈ from the sweep",
                model.name
            );
            assert!(
                (&ws3.dtau_dq - &dq).amax() < 1e-9 * scale,
                "{}: fused ∂τ/∂q",
                model.name
            );
            assert!(
                (&ws3.dtau_dv - &dv).amax() < 1e-9 * scale,
                "{}: fused ∂τ/∂q̇",
                model.name
            );
            // M as a by-product equals CRBA's.
            crba(model, &mut d2, &q);
            assert!(
                (&ws.m - &d2.m).amax() < 1e-12 * d2.m.amax(),
                "{}: M from the derivatives {} vs CRBA {}",
                model.name,
                ws.m,
                d2.m
            );
        }
    }
}
