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
    let (plant, warnings) = match RigidBodyPlant::from_files_with_warnings(urdf, config) {
        Ok(p) => p,
        Err(kle3_robots::RobotError::Urdf(kle3_robots::UrdfError::NoJoints { .. })) => {
            return fixed_only(urdf, as_json)
        }
        Err(e) => return Err(e.to_string()),
    };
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
    // A state too large for the arithmetic (q = 1e308 overflows the joint transforms) gave
    // tables of NaN printed as results.
    let quantities = [
        ("the mass matrix M(q)", m.iter().all(|x| x.is_finite())),
        (
            "the bias C(q, v)v + g(q)",
            bias.iter().all(|x| x.is_finite()),
        ),
        ("q̈ = ABA(q, v, tau)", qdd.iter().all(|x| x.is_finite())),
        ("∂q̈/∂q", dq.iter().all(|x| x.is_finite())),
        ("∂q̈/∂v", dv.iter().all(|x| x.is_finite())),
    ];
    let bad: Vec<&str> = quantities.iter().filter(|q| !q.1).map(|q| q.0).collect();
    if !bad.is_empty() {
        let largest = |xs: &[f64]| xs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        return Err(format!(
            "{}: at the state given (largest |q| {:e}, |v| {:e}, |tau| {:e}) {} not finite; \
             expected a state at which the dynamics can be evaluated (of physical size)",
            urdf.display(),
            largest(&q),
            largest(&v),
            largest(&tau),
            match bad.len() {
                1 => format!("{} is", bad[0]),
                _ => format!("{} are", bad.join(", ")),
            }
        ));
    }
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
        let out = json!({"robot": model.name, "nq": n, "warnings": warnings, "total_moving_mass": model.moving_mass(), "joints": joints, "actuators": acts,
            "state": {"q": q, "v": v, "tau": tau}, "mass_matrix": rows(&m), "bias": bias, "qdd": qdd,
            "dqdd_dq": rows(&dq), "dqdd_dv": rows(&dv)});
        return serde_json::to_string_pretty(&out).map_err(|e| e.to_string());
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot `{}`: {n} joint{}, moving mass {} kg",
        model.name,
        if n == 1 { "" } else { "s" },
        num(model.moving_mass())
    );
    for w in &warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    let _ = writeln!(
        s,
        "\n{:<4}{:<22}{:<10}{:<22}{:<22}{:>10}  limits [lower, upper] effort",
        "#", "joint", "type", "parent", "axis", "mass kg"
    );
    for (i, b) in model.bodies.iter().enumerate() {
        let (t, a) = kind(&b.kind);
        let _ = writeln!(
            s,
            "{:<4}{:<22}{:<10}{:<22}{:<22}{:>10}  [{}, {}] {}",
            i,
            b.joint_name,
            t,
            parent_name(b.parent),
            format!("({:.3}, {:.3}, {:.3})", a[0], a[1], a[2]),
            num(b.inertia.mass),
            num(b.limits.lower),
            num(b.limits.upper),
            num(b.limits.effort)
        );
    }
    let _ = writeln!(s, "\nactuators:");
    if act.is_empty() {
        let _ = writeln!(s, "  (none: give a robot config with [[actuators]])");
    }
    for (j, g, l) in &act {
        let _ = writeln!(s, "  {j}: gear {g}, u in [{}, {}]", l[0], l[1]);
    }
    let _ = writeln!(
        s,
        "\nat q = {}, v = {}, tau = {}:",
        list(&q),
        list(&v),
        list(&tau)
    );
    let _ = writeln!(s, "mass matrix M(q):\n{}", matrix(&m));
    let _ = writeln!(s, "bias C(q, v)v + g(q): {}", list(&bias));
    let _ = writeln!(s, "q̈ = ABA(q, v, tau): {}", list(&qdd));
    let _ = writeln!(s, "∂q̈/∂q:\n{}∂q̈/∂v:\n{}", matrix(&dq), matrix(&dv));
    Ok(s)
}

/// The most joints whose n × n matrices the text prints (a 4999-joint chain printed three
/// tables of 25 million entries, ≈ 1 GB, over minutes); `--json` has every entry.
pub const MAX_PRINTED_JOINTS: usize = 40;

/// A number in at most 10 characters: 6 significant digits, scientific when tiny or huge,
/// `inf` for an absent limit (`--json` has every digit).
fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let t = format!("{v:.6}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        t.to_string()
    } else {
        format!("{v:.3e}")
    }
}

fn list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")
    )
}

/// Rows of right-aligned numbers; entries below 1e-12 of the largest print as 0 (rounding).
/// Above [`MAX_PRINTED_JOINTS`] rows, one line saying so.
fn matrix(m: &Matrix) -> String {
    if m.nrows() > MAX_PRINTED_JOINTS {
        return format!(
            "  ({} × {}: not printed above {MAX_PRINTED_JOINTS} joints; --json gives every entry)\n",
            m.nrows(),
            m.ncols()
        );
    }
    let scale = m.amax();
    let mut s = String::new();
    for i in 0..m.nrows() {
        s.push_str("  ");
        for j in 0..m.ncols() {
            let v = m[(i, j)];
            let v = if v.abs() <= 1e-12 * scale { 0.0 } else { v };
            s.push_str(&format!("{:>12}", num(v)));
        }
        s.push('\n');
    }
    s
}

/// A URDF without a moving joint: one rigid body (its mass, centre of mass and inertia).
fn fixed_only(urdf: &Path, as_json: bool) -> Result<String, String> {
    let file = urdf.display().to_string();
    let text = kle3_robots::read_urdf_text(urdf).map_err(|e| e.to_string())?;
    let l = kle3_robots::parse_urdf_fixed(&text, &file).map_err(|e| e.to_string())?;
    let b = &l.model.base_inertia;
    let c = [b.com.x, b.com.y, b.com.z];
    if as_json {
        let out = json!({"robot": l.model.name, "nq": 0, "warnings": l.warnings, "mass": b.mass,
            "com": c, "inertia_com": rows(&Matrix::from_fn(3, 3, |i, j| b.inertia_com[(i, j)]))});
        return serde_json::to_string_pretty(&out).map_err(|e| e.to_string());
    }
    let mut s = String::new();
    for w in &l.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    let _ = writeln!(
        s,
        "robot `{}`: no moving joint — one rigid body of mass {} kg, centre of mass {} m in the root link's frame",
        l.model.name,
        num(b.mass),
        list(&c)
    );
    let _ = writeln!(
        s,
        "inertia at the centre of mass [kg·m²]:\n{}",
        matrix(&Matrix::from_fn(3, 3, |i, j| b.inertia_com[(i, j)]))
    );
    Ok(s)
}
