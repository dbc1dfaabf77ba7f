//! Runs and their outputs that must not hurt the user: concurrent runs, unwritable or reused
//! output folders, a run name that is a path, planning that fell back to μ — each failure once
//! seen has a regression test named after it.

use std::path::{Path, PathBuf};
use std::process::Command;

use kle3::experiment::Experiment;

#[path = "support/edits.rs"]
mod edits;
use edits::*;

fn kle3() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kle3"))
}

fn csv_is_whole(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let n = lines.next().unwrap().split(',').count();
    let mut rows = 0;
    for l in lines {
        assert_eq!(
            l.split(',').count(),
            n,
            "{}: a row with the wrong field count",
            path.display()
        );
        rows += 1;
    }
    assert!(rows > 0, "{}", path.display());
}

#[test]
fn two_simultaneous_runs_of_the_same_file_keep_both_results_intact() {
    let cwd = std::env::temp_dir().join(format!("kle3-concurrent-{}", std::process::id()));
    std::fs::create_dir_all(&cwd).unwrap();
    let file = root().join("examples").join(POINT);
    let spawn = || {
        kle3()
            .current_dir(&cwd)
            .arg("run")
            .arg(&file)
            .args(["--set", "run.duration=4"])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let outs: Vec<String> = [a, b]
        .into_iter()
        .map(|c| {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success());
            let text = String::from_utf8_lossy(&o.stdout).into_owned();
            let line = text
                .lines()
                .find(|l| l.contains("written: "))
                .unwrap()
                .to_string();
            line.split("written: ")
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_ne!(outs[0], outs[1], "both runs wrote into {}", outs[0]);
    for o in &outs {
        let dir = cwd.join(o);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert!(s.is_object());
        for f in ["trajectory.csv", "baseline_policy_only.csv"] {
            csv_is_whole(&dir.join(f));
        }
        assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with(".writing")));
    }
    let _ = std::fs::remove_dir_all(&cwd);
}

#[test]
fn an_unwritable_output_folder_is_refused_before_simulating() {
    // A file where the folder's parent should be: no folder can be made there. The run asked
    // for would simulate 10⁵ s (minutes); the error comes before any of it.
    let blocker = std::env::temp_dir().join(format!("kle3-blocker-{}", std::process::id()));
    std::fs::write(&blocker, b"").unwrap();
    let out = kle3()
        .arg("run")
        .arg(root().join("examples").join(POINT))
        .args(["--set", "run.duration=1e5", "--out"])
        .arg(blocker.join("out"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&blocker.join("out").display().to_string()),
        "{err}"
    );
    let _ = std::fs::remove_file(&blocker);
}

#[test]
fn a_rerun_into_a_folder_with_more_trials_names_the_files_it_did_not_rewrite() {
    // `--trials 3 --out X` then `--trials 1 --out X` left trial_00..02/ beside a summary.json of
    // one trial, silently.
    let path = root().join("examples").join(POINT);
    let load = |trials: &str| {
        Experiment::load_with(
            &path,
            &["run.duration=1.0".into(), format!("run.trials={trials}")],
        )
        .unwrap()
    };
    let out = std::env::temp_dir().join(format!("kle3-rerun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let three = load("3");
    let stale = three
        .write_outputs(&three.run_with(None, None, &|| ()).unwrap(), &out)
        .unwrap();
    assert!(stale.is_empty(), "a fresh folder: {stale:?}");
    let one = load("1");
    let stale = one
        .write_outputs(&one.run_with(None, None, &|| ()).unwrap(), &out)
        .unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    assert!(
        !stale.is_empty()
            && stale.iter().all(|p| p.starts_with("trial_00")
                || p.starts_with("trial_01")
                || p.starts_with("trial_02")),
        "{stale:?}"
    );
    assert!(
        stale.contains(&PathBuf::from("trial_02/trajectory.csv")),
        "{stale:?}"
    );
}

#[test]
fn planning_that_falls_back_to_mu_is_counted_in_the_summary_and_warned_about() {
    // A KL weight that overflows J made every cycle fall back to μ, and the run said nothing:
    // KL-E3's row looked like a run that found nothing to explore.
    let path = root().join("examples").join(POINT);
    let summary = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let exp = Experiment::load_with(&path, &set).unwrap();
        let r = exp.run_with(None, None, &|| ()).unwrap();
        r.trials[0].kl_e3.summary.clone()
    };
    let s = summary(&["run.duration=2.0", "explore.kl_weight=1e308"]);
    let planned = s["planning_cycles"].as_u64().unwrap();
    assert!(planned > 0, "{s}");
    assert_eq!(
        s["planning_fallbacks"]["non_finite_objective"], planned,
        "{s}"
    );
    assert_eq!(
        s["first_planning_fallback"]["why"],
        "the planning rollout gave a non-finite objective"
    );
    let s = summary(&["run.duration=2.0"]);
    assert_eq!(
        s["planning_fallbacks"],
        serde_json::json!({"invalid_importance": 0, "non_finite_objective": 0, "non_finite_adjoint": 0})
    );
    assert!(s["first_planning_fallback"].is_null());
    // And `kle3 run` says so.
    let out = std::env::temp_dir().join(format!("kle3-fallbacks-{}", std::process::id()));
    let o = kle3()
        .args([
            "run",
            path.to_str().unwrap(),
            "--set",
            "run.duration=2.0",
            "--set",
            "explore.kl_weight=1e308",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "warning: trial 0: {planned} of {planned} planning cycles fell back to μ"
        )),
        "{err}"
    );
}

#[test]
fn a_run_name_that_is_a_path_is_refused_not_written_outside_runs() {
    // `[run] name = "../../etc"` made the default output folder runs/../../etc-<time>.
    for name in ["../../etc", "a/b", "", ".."] {
        let e = refused(
            POINT,
            &[("[run]\n", &format!("[run]\nname = {name:?}\n") as &str)],
        );
        assert!(
            e.message.contains(&format!(
                "[run] name = {name:?}: expected a plain folder name"
            )),
            "{name}: {e}"
        );
    }
}
