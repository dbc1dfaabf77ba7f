//! `kle3 inspect`: a URDF robot's tree, masses, limits and actuation, and its dynamics at a state.

use std::fmt::Write as _;
use std::path::Path;

use kle3_core::{Matrix, Plant, Vector};
use kle3_robots::{aba, rnea, Data, JointKind, RigidBodyPlant};
use serde_json::json;

/// Parses "0.1,0.2,…" into exactly `n` numbers; `what` names the option in errors.
pub fn parse_list(text: Option<&str>, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let Some(text) = text else {
        return Ok(vec![0.0; n]);
    };
    let vals: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
    let vals =
        vals.map_err(|e| format!("--{what} {text}: {e}; expected {n} comma-separated numbers"))?;
    if vals.len() != n {
        return Err(format!(
            "--{what} has {} numbers; expected {n} (one per joint, in tree order)",
            vals.len()
        ));
    }
    if let Some(v) = vals.iter().find(|v| !v.is_finite()) {
        return Err(format!("--{what}: {v} is not finite"));
    }
    Ok(vals)
}

fn rows(m: &Matrix) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Runs the inspection; returns the text (or JSON) to print.
pub fn inspect(
    urdf: &Path,
    config: Option<&Path>,
    q: Option<&str>,
    v: Option<&str>,
    tau: Option<&str>,
    as_json: bool,
) -> Result<String, String> {
    let plant = RigidBodyPlant::from_files(urdf, config).map_err(|e| e.to_string())?;
    let model = plant.model();
    let n = model.nq();
    let (q, v, tau) = (
        parse_list(q, n, "q")?,
        parse_list(v, n, "v")?,
        parse_list(tau, n, "tau")?,
    );
    let mut d = Data::<f64>::new(model);
    let m = plant.mass_matrix(&q);
    rnea(model, &mut d, &q, &v, &vec![0.0; n], None);
    let bias: Vec<f64> = d.out.iter().copied().collect();
    aba(model, &mut d, &q, &v, &tau, None);
    let qdd: Vec<f64> = d.out.iter().copied().collect();
    // Jacobians of q̈ at (q, v) with joint torques τ (u = 0: τ given directly).
    let x = Vector::from_iterator(2 * n, q.iter().chain(v.iter()).copied());
    let nu = plant.dims().nu;
    let (mut fx, mut fu) = (Matrix::zeros(2 * n, 2 * n), Matrix::zeros(2 * n, nu));
    plant.jacobians(&x, &Vector::zeros(nu), &mut fx, &mut fu);
    let dq = fx.view((n, 0), (n, n)).clone_owned();
    let dv = fx.view((n, n), (n, n)).clone_owned();
    let kind = |k: &JointKind| match k {
        JointKind::Revolute(a) => ("revolute", [a.x, a.y, a.z]),
        JointKind::Prismatic(a) => ("prismatic", [a.x, a.y, a.z]),
    };
    let parent_name =
        |p: Option<usize>| p.map_or("(base)".to_string(), |i| model.bodies[i].joint_name.clone());
    let act: Vec<(String, f64, [f64; 2])> = (0..nu)
        .map(|k| {
            let i = (0..n)
                .find(|&i| plant.actuation()[(i, k)] != 0.0)
                .unwrap_or(0);
            (
                model.bodies[i].joint_name.clone(),
                plant.actuation()[(i, k)],
                [
                    plant.control_bounds().lower[k],
                    plant.control_bounds().upper[k],
                ],
            )
        })
        .collect();
    if as_json {
        let joints: Vec<_> = model
            .bodies
            .iter()
            .map(|b| {
                let (t, axis) = kind(&b.kind);
                json!({"name": b.joint_name, "type": t, "axis": axis, "parent": parent_name(b.parent), "link": b.link_name,
                       "mass": b.inertia.mass, "com": [b.inertia.com.x, b.inertia.com.y, b.inertia.com.z],
                       "limits": {"lower": b.limits.lower, "upper": b.limits.upper, "effort": b.limits.effort, "velocity": b.limits.velocity},
                       "damping": b.damping, "armature": b.armature, "stiffness": b.stiffness})
            })
            .collect();
        let acts: Vec<_> = act
            .iter()
            .map(|(j, g, l)| json!({"joint": j, "gear": g, "limit": l}))
            .collect();
        let out = json!({"robot": model.name, "nq": n, "total_moving_mass": model.moving_mass(), "joints": joints, "actuators": acts,
            "state": {"q": q, "v": v, "tau": tau}, "mass_matrix": rows(&m), "bias": bias, "qdd": qdd,
            "dqdd_dq": rows(&dq), "dqdd_dv": rows(&dv)});
        return serde_json::to_string_pretty(&out).map_err(|e| e.to_string());
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot `{}`: {n} joints, moving mass {:.6} kg",
        model.name,
        model.moving_mass()
    );
    let _ = writeln!(
        s,
        "\n{:<4}{:<22}{:<10}{:<22}{:<22}{:>10}  limits [lower, upper] effort",
        "#", "joint", "type", "parent", "axis", "mass kg"
    );
    for (i, b) in model.bodies.iter().enumerate() {
        let (t, a) = kind(&b.kind);
        let _ = writeln!(
            s,
            "{:<4}{:<22}{:<10}{:<22}{:<22}{:>10.5}  [{}, {}] {}",
            i,
            b.joint_name,
            t,
            parent_name(b.parent),
            format!("({:.3}, {:.3}, {:.3})", a[0], a[1], a[2]),
            b.inertia.mass,
            b.limits.lower,
            b.limits.upper,
            b.limits.effort
        );
    }
    let _ = writeln!(s, "\nactuators:");
    if act.is_empty() {
        let _ = writeln!(s, "  (none: give a robot config with [[actuators]])");
    }
    for (j, g, l) in &act {
        let _ = writeln!(s, "  {j}: gear {g}, u in [{}, {}]", l[0], l[1]);
    }
    let _ = writeln!(s, "\nat q = {q:?}, v = {v:?}, tau = {tau:?}:");
    let _ = writeln!(s, "mass matrix M(q):{m}");
    let _ = writeln!(s, "bias C(q, v)v + g(q): {bias:?}");
    let _ = writeln!(s, "q̈ = ABA(q, v, tau): {qdd:?}");
    let _ = writeln!(s, "∂q̈/∂q:{dq}∂q̈/∂v:{dv}");
    Ok(s)
}
