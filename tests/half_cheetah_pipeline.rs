//! The half-cheetah pipeline (examples/half_cheetah/) shortened: the shipped stage files with
//! fewer ARS iterations and shorter runs, in a temporary folder, through the `kle3` binary —
//! train, explore, gallop on the saved GPs, the least-squares model and the world, compare.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn kle3(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args(args)
        .output()
        .expect("kle3 runs");
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "kle3 {args:?} failed:\n{so}\n{se}");
    so
}

/// A stage file with the repository's robot paths absolute, the runs in `runs`, and the
/// replacements applied (each must match: a test of a file that changed must not pass silently).
fn stage(tmp: &Path, runs: &Path, name: &str, edits: &[(&str, &str)]) -> String {
    let src = root().join("examples/half_cheetah").join(name);
    let mut text = std::fs::read_to_string(&src).unwrap();
    text = text
        .replace(
            "\"../../robots/",
            &format!("\"{}/robots/", root().display()),
        )
        .replace(
            "\"../../runs/half_cheetah/",
            &format!("\"{}/", runs.display()),
        );
    for (a, b) in edits {
        assert!(text.contains(a), "{name} has no `{a}`");
        text = text.replace(a, b);
    }
    let path = tmp.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_shortened_half_cheetah_pipeline_runs_end_to_end() {
    let tmp = std::env::temp_dir().join(format!("kle3-cheetah-{}", std::process::id()));
    let runs = tmp.join("runs");
    std::fs::create_dir_all(&runs).unwrap();
    let r = |s: &str| runs.join(s).display().to_string();
    // 1. ARS as shipped (40 iterations; 8 s in release): with 4 iterations the least-squares
    // model closed with the policy is not stable (max Re λ = +9.3), and explore.toml refuses it.
    let stand = stage(&tmp, &runs, "stand.toml", &[]);
    kle3(&["train", &stand, "--out", &r("stand")]);
    let summary = json(&runs.join("stand/summary.json"));
    assert_eq!(
        summary["final_eval_steps"], 300,
        "the standing policy stands the whole episode"
    );
    // 2. KL-E3 and noise as shipped (20 s; 1 s wall in release).
    let explore = stage(&tmp, &runs, "explore.toml", &[]);
    // The least-squares model refuses an input given twice (it was fitted, rank-deficient, and
    // the policy was then refused for want of a Lyapunov function).
    let twice = Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args([
            "validate",
            &explore,
            "--set",
            r#"model.inputs=["rootz","rootz"]"#,
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&twice.stderr);
    assert!(
        !twice.status.success()
            && err.contains("[model] inputs: `rootz` is given twice (inputs[0] and inputs[1])"),
        "{err}"
    );
    kle3(&["run", &explore, "--out", &r("explore")]);
    for f in ["learned_model.json", "learned_model_noise.json"] {
        assert!(runs.join("explore").join(f).exists(), "{f}");
    }
    // A run's data set is a data set the least-squares model fits (its rate columns are named).
    let fit = Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args([
            "validate",
            &explore,
            "--set",
            "policy.certify=false",
            "--set",
        ])
        .arg(format!(
            "model.data=\"{}\"",
            runs.join("explore/dataset.csv").display()
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&fit.stderr);
    assert!(
        fit.status.success() && err.contains("9 rates fitted"),
        "{err}"
    );
    // Both stand: the worst pitch and height of either run (the full run: pitch −0.12–0.13 rad,
    // height −0.21 to −0.04 m about the rest pose's −0.12).
    for f in ["trajectory.csv", "baseline_noise.csv"] {
        let text = std::fs::read_to_string(runs.join("explore").join(f)).unwrap();
        let mut lines = text.lines();
        let h: Vec<&str> = lines.next().unwrap().split(',').collect();
        let (iz, ip) = (
            h.iter().position(|c| *c == "rootz").unwrap(),
            h.iter().position(|c| *c == "rooty").unwrap(),
        );
        for l in lines {
            let v: Vec<&str> = l.split(',').collect();
            let (z, p): (f64, f64) = (v[iz].parse().unwrap(), v[ip].parse().unwrap());
            assert!(
                p.abs() < 0.6 && (-0.35..0.3).contains(&z),
                "{f}: pitch {p}, height {z}"
            );
        }
    }
    // A saved GP whose input_names repeat a name is refused (it was accepted, feeding one
    // state into two inputs and none into the other).
    let mut gp = json(&runs.join("explore/learned_model.json"));
    gp["input_names"][1] = gp["input_names"][0].clone();
    let bad_gp = tmp.join("twice.json");
    std::fs::write(&bad_gp, gp.to_string()).unwrap();
    let gallop = stage(&tmp, &runs, "gallop_kle3.toml", &[]);
    let twice = Command::new(env!("CARGO_BIN_EXE_kle3"))
        .args(["validate", &gallop, "--set"])
        .arg(format!("model.file=\"{}\"", bad_gp.display()))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&twice.stderr);
    assert!(
        !twice.status.success()
            && err.contains(
                "input_names: `rootz` is given twice (input_names[0] and input_names[1])"
            ),
        "{err}"
    );
    // 3. The gallop runs, 2 trials of 1 s (shipped: 5 of 10 s), on every model.
    let short = [
        ("duration = 10.0", "duration = 1.0"),
        ("trials = 5", "trials = 2"),
    ];
    for m in ["kle3", "noise", "least_squares", "true"] {
        let f = stage(&tmp, &runs, &format!("gallop_{m}.toml"), &short);
        kle3(&["run", &f, "--out", &r(&format!("gallop_{m}"))]);
    }
    // The world's planner predicts what the world's step does: with soft contacts both take
    // the contact model's 4 RK4 substeps per control period (before planning substeps, one RK4
    // step per period left the world's trajectory by 0.08–0.23 rad/s on the joint rates over the
    // horizon). The same operations: agreement to rounding.
    let f = stage(&tmp, &runs, "gallop_true.toml", &short);
    let bench: serde_json::Value =
        serde_json::from_str(&kle3(&["bench", &f, "--cycles", "2", "--json"])).unwrap();
    assert_eq!(bench["planning"], "rk4, 4 substeps per 0.01 s step");
    let err = bench["plan_step_error"].as_array().unwrap();
    assert_eq!(err.len(), 18);
    for e in err {
        let (abs, scale) = (
            e["max_abs_error"].as_f64().unwrap(),
            e["max_abs"].as_f64().unwrap(),
        );
        assert!(abs <= 1e-9 * scale.max(1e-3), "{e}");
    }
    // 4. The figures.
    let fa = r("figure_a");
    kle3(&[
        "compare",
        &fa,
        "--column",
        "min_delta",
        "--log",
        "--series",
        &format!("KL-E3={}:trajectory.csv", r("explore")),
        "--series",
        &format!("noise={}:baseline_noise.csv", r("explore")),
    ]);
    let a = json(&runs.join("figure_a.json"));
    let (ke, no) = (
        a["series"]["KL-E3"]["final_mean"].as_f64().unwrap(),
        a["series"]["noise"]["final_mean"].as_f64().unwrap(),
    );
    // The shipped run (seed 0): 99.98 against 4.25. Asserted: KL-E3's data set's smallest
    // importance is more than twice the noise's (at 2 s it already is: ≈ 95 against ≈ 2.3).
    assert!(ke > 2.0 * no, "min δ: KL-E3 {ke}, noise {no}");
    let fb = r("figure_b");
    kle3(&[
        "compare",
        &fb,
        "--column",
        "rootx",
        "--relative",
        "--series",
        &format!("kle3={}:trajectory.csv", r("gallop_kle3")),
        "--series",
        &format!("noise={}:trajectory.csv", r("gallop_noise")),
        "--series",
        &format!("ls={}:trajectory.csv", r("gallop_least_squares")),
        "--series",
        &format!("true={}:trajectory.csv", r("gallop_true")),
    ]);
    let b = json(&runs.join("figure_b.json"));
    for k in ["kle3", "noise", "ls", "true"] {
        assert_eq!(b["series"][k]["runs"], 2, "{k}");
        assert!(b["series"][k]["final_mean"].as_f64().unwrap().is_finite());
    }
    assert!(runs.join("figure_b.svg").exists());
    let _ = std::fs::remove_dir_all(&tmp);
}
