//! Soft ground contact: a closed-form resting depth, exact Jacobians in contact, and the
//! half-cheetah settling on the ground.

use kle3_core::{central_difference_jacobians, Matrix, Plant, Vector};
use kle3_robots::spatial::Inertia;
use kle3_robots::{urdf_dir, ContactParams, ContactPoint, JointKind, ModelBuilder, RigidBodyPlant};
use nalgebra::{Matrix3, Vector3};

/// A ball of mass m on a vertical slider (z) and a horizontal slider (x).
fn ball(params: ContactParams) -> RigidBodyPlant {
    let mut b = ModelBuilder::new("ball");
    let zero = Inertia::zero();
    let x = b.body(
        "x",
        None,
        JointKind::Prismatic(Vector3::x()),
        (Matrix3::identity(), Vector3::zeros()),
        zero,
    );
    let z = b.body(
        "z",
        Some(x),
        JointKind::Prismatic(Vector3::z()),
        (Matrix3::identity(), Vector3::zeros()),
        Inertia {
            mass: 2.0,
            com: Vector3::zeros(),
            inertia_com: Matrix3::identity() * 0.01,
        },
    );
    RigidBodyPlant::new(b.build(), &[(0, 1.0, [-10.0, 10.0])]).with_contacts(
        vec![ContactPoint {
            body: z,
            position: Vector3::zeros(),
            radius: 0.1,
        }],
        params,
    )
}

#[test]
fn a_resting_ball_sinks_by_weight_over_stiffness() {
    let p = ContactParams {
        stiffness: 1e4,
        damping: 50.0,
        friction: 0.5,
        smoothing: 1e-5,
        ..Default::default()
    };
    let plant = ball(p);
    let mut x = Vector::from_vec(vec![0.0, 0.15, 0.0, 0.0]);
    let (u, mut next) = (Vector::zeros(1), Vector::zeros(4));
    for _ in 0..3000 {
        plant.step(&x, &u, 0.002, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    let depth = 0.1 - x[1];
    let expect = 2.0 * 9.81 / 1e4;
    assert!(
        (depth - expect).abs() < 0.02 * expect,
        "depth {depth:e} vs m g / k = {expect:e}"
    );
    assert!(x[3].abs() < 1e-6, "at rest: ż = {}", x[3]);
}

#[test]
fn friction_stops_a_sliding_ball() {
    let plant = ball(ContactParams {
        stiffness: 1e4,
        damping: 50.0,
        friction: 0.5,
        ..Default::default()
    });
    let mut x = Vector::from_vec(vec![0.0, 0.098, 1.0, 0.0]);
    let (u, mut next) = (Vector::zeros(1), Vector::zeros(4));
    for _ in 0..1000 {
        plant.step(&x, &u, 0.002, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    // Coulomb: stops after v²/(2 μ g) ≈ 0.102 m.
    assert!(x[2].abs() < 0.02, "sliding velocity {}", x[2]);
    assert!(
        (x[0] - 1.0 / (2.0 * 0.5 * 9.81)).abs() < 0.02,
        "slid {} m",
        x[0]
    );
}

#[test]
fn jacobians_in_contact_are_exact() {
    let d = urdf_dir();
    let plant = RigidBodyPlant::from_files(
        &d.join("half_cheetah.urdf"),
        Some(&d.join("half_cheetah.toml")),
    )
    .unwrap();
    assert_eq!(plant.contacts().len(), 16);
    // Torso low enough that the back foot is in contact, moving and sliding.
    let mut x = Vector::zeros(18);
    x[1] = -0.15;
    x[2] = 0.1;
    x[5] = 0.3;
    x[9] = 0.5;
    x[10] = -0.2;
    x[11] = 0.3;
    let u = Vector::from_element(6, 0.2);
    let mut f = Vector::zeros(18);
    plant.dynamics(&x, &u, &mut f);
    let (mut fx, mut fu) = (Matrix::zeros(18, 18), Matrix::zeros(18, 6));
    let (mut fx2, mut fu2) = (fx.clone(), fu.clone());
    plant.jacobians(&x, &u, &mut fx, &mut fu);
    central_difference_jacobians(&plant, &x, &u, &mut fx2, &mut fu2);
    let scale = fx2.amax();
    assert!(
        scale > 100.0,
        "the state must be in contact (stiff terms): {scale}"
    );
    assert!(
        (&fx - &fx2).amax() < 1e-6 * scale,
        "f_x differs by {:e} (scale {scale:e})",
        (&fx - &fx2).amax()
    );
    assert!((&fu - &fu2).amax() < 1e-6 * fu2.amax());
}

#[test]
fn the_half_cheetah_settles_on_the_ground() {
    let d = urdf_dir();
    let plant = RigidBodyPlant::from_files(
        &d.join("half_cheetah.urdf"),
        Some(&d.join("half_cheetah.toml")),
    )
    .unwrap();
    let mut x = Vector::zeros(18);
    let (u, mut next) = (Vector::zeros(6), Vector::zeros(18));
    for _ in 0..300 {
        plant.step(&x, &u, 0.01, &mut next);
        std::mem::swap(&mut x, &mut next);
        assert!(x.iter().all(|v| v.is_finite()));
    }
    let speed = x.rows(9, 9).amax();
    assert!(speed < 0.05, "at rest after 3 s: max |q̇| = {speed}");
    // rootz: the torso (0.7 m at q = 0) comes down until the feet carry it.
    assert!(x[1] < 0.0 && x[1] > -0.4, "torso height change {}", x[1]);
}

#[test]
fn contact_jacobians_stay_finite_far_above_the_ground() {
    // Regression: with the torso's contact spheres ~0.7 m up, the smooth contact switch
    // 1/(1 + e^{d/w}) overflowed and its dual-number derivative was ∞/∞ = NaN.
    let d = urdf_dir();
    let plant = RigidBodyPlant::from_files(
        &d.join("half_cheetah.urdf"),
        Some(&d.join("half_cheetah.toml")),
    )
    .unwrap();
    for height in [0.05, 0.5, 2.0] {
        let mut x = Vector::from_fn(18, |i, _| 0.05 * (i as f64).sin());
        x[1] = height;
        let u = Vector::from_element(6, 0.1);
        let (mut fx, mut fu) = (Matrix::zeros(18, 18), Matrix::zeros(18, 6));
        let (mut fx2, mut fu2) = (fx.clone(), fu.clone());
        plant.jacobians(&x, &u, &mut fx, &mut fu);
        assert!(
            fx.iter().chain(fu.iter()).all(|v| v.is_finite()),
            "rootz = {height}: non-finite Jacobians"
        );
        central_difference_jacobians(&plant, &x, &u, &mut fx2, &mut fu2);
        let scale = fx2.amax().max(1.0);
        assert!(
            (&fx - &fx2).amax() < 1e-6 * scale,
            "rootz = {height}: f_x differs by {:e} (scale {scale:e})",
            (&fx - &fx2).amax()
        );
    }
}
