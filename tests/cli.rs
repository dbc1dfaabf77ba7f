//! The `kle3` binary: help, version, and the shipped demo end to end.

use std::process::Command;

fn kle3() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kle3"))
}

#[test]
fn help_lists_the_demo_and_version_prints_the_crate_version() {
    let out = kle3().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("demo"), "{text}");
    let out = kle3().arg("--version").output().unwrap();
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("kle3 {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn demo_balances_the_pendulum_and_writes_its_trajectory() {
    let dir = std::env::temp_dir().join(format!("kle3-demo-{}", std::process::id()));
    let out = kle3()
        .args(["demo", "--duration", "4", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,x,theta1,theta2,x_dot,theta1_dot,theta2_dot,force,V"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001, "4 s at 500 Hz plus the initial state");
    let last = rows.last().unwrap();
    assert!(
        last[2].abs() < 0.02 && last[3].abs() < 0.02,
        "links upright at the end: {last:?}"
    );
    assert!(
        last[8] < 0.05 * rows[0][8],
        "V fell: {} -> {}",
        rows[0][8],
        last[8]
    );
    assert!(
        rows.iter().all(|r| r[7].abs() <= 100.0),
        "force within its limit"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn demo_with_the_papers_zero_cart_weight_explains_why_it_cannot_be_solved() {
    let dir = std::env::temp_dir().join(format!("kle3-demo0-{}", std::process::id()));
    let out = kle3()
        .args(["demo", "--q-cart", "0", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("imaginary axis") && err.contains("Q does not penalise it"),
        "{err}"
    );
}

#[test]
fn demo_rejects_a_non_positive_duration() {
    let out = kle3().args(["demo", "--duration", "-1"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("duration = -1"));
}
