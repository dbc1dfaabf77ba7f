//! The plugin template (plugins/template) as a newcomer uses it: built in the workspace and, copied
//! out of it with kle3-core as a path dependency, built on its own; both load and run
//! examples/template_plugin.toml.

mod common;

use std::path::{Path, PathBuf};

use common::{build_plugins, plugin_path};
use kle3::experiment::{load_plugin, Experiment, ExperimentFile};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Fraction of a run's steps with θ within 0.2 rad of the bump's centre (0.5 rad).
fn near_bump(records: &[kle3::experiment::StepRecord]) -> f64 {
    records
        .iter()
        .filter(|r| (r.x[0] - 0.5).abs() < 0.2)
        .count() as f64
        / records.len() as f64
}

/// Runs the template experiment with `plugin` (a name or a path) and checks what it shows.
fn runs_the_template_experiment(plugin: &str) {
    let text = std::fs::read_to_string(root().join("examples/template_plugin.toml"))
        .unwrap()
        .replace("\"kle3_plugin_template\"", &format!("{plugin:?}"));
    let exp = Experiment::from_file(
        ExperimentFile::parse(&text, &root().join("examples/template_plugin.toml")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(exp.plugins()[0].name, "template");
    let report = exp.run(Some(1), Some(0)).unwrap();
    let (e, b) = (&report.trials[0].kl_e3, &report.trials[0].baselines[0].1);
    // Over seeds 0–7 of the shipped file (10 s) KL-E3 spends 0.22–0.25 of the run within
    // 0.2 rad of the bump and LQR alone none: the threshold is half the smallest.
    assert!(near_bump(&e.records) > 0.11, "{}", near_bump(&e.records));
    assert_eq!(near_bump(&b.records), 0.0);
    assert!(e.summary["windows"].as_u64().unwrap() > 10, "{}", e.summary);
    assert_eq!(e.summary["bound_held_with_model_counterfactual"], true);
}

#[test]
fn the_template_plugin_built_in_the_workspace_runs_its_experiment() {
    build_plugins();
    runs_the_template_experiment("kle3_plugin_template");
}

#[test]
fn the_template_copied_out_of_the_workspace_builds_and_runs() {
    // A newcomer's crate: the template's folder elsewhere, kle3-core by path.
    let dir = std::env::temp_dir().join(format!("kle3-template-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let template = root().join("plugins/template");
    let manifest = std::fs::read_to_string(template.join("Cargo.toml")).unwrap();
    let core = root().join("core");
    let manifest = manifest.replace(
        "kle3-core = { path = \"../../core\" }",
        &format!("kle3-core = {{ path = {:?} }}", core.display().to_string()),
    ) + "\n[workspace]\n";
    assert!(
        manifest.contains(&core.display().to_string()),
        "the path line is in the template"
    );
    std::fs::write(dir.join("Cargo.toml"), manifest).unwrap();
    std::fs::copy(template.join("src/lib.rs"), dir.join("src/lib.rs")).unwrap();
    // The workspace's lock file pins the same dependency versions, so the build needs no network.
    std::fs::copy(root().join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
    let profile_dir = common::profile_dir();
    let release = profile_dir.file_name().unwrap() == "release";
    let target = profile_dir.parent().unwrap().join("template-standalone");
    let mut cmd = std::process::Command::new(env!("CARGO"));
    cmd.current_dir(&dir)
        .args(["build", "-q", "--offline"])
        .env("CARGO_TARGET_DIR", &target);
    if release {
        cmd.arg("--release");
    }
    let status = cmd.status().expect("cargo runs");
    assert!(status.success(), "the copied template did not build");
    let lib = target
        .join(if release { "release" } else { "debug" })
        .join(plugin_path("kle3_plugin_template").file_name().unwrap());
    let p = load_plugin(&lib, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.type_names(), vec!["pendulum", "bump"]);
    drop(p);
    runs_the_template_experiment(&lib.display().to_string());
    let _ = std::fs::remove_dir_all(Path::new(&dir));
}
