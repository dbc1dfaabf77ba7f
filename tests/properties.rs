//! Property tests of the two parsers a user feeds files to: the experiment file and the URDF
//! loader. Inputs are the shipped files mutated at random (lines deleted, duplicated or
//! truncated; values replaced by hostile ones: NaN, ±1e400, −1, huge integers, strings, empty
//! arrays, tables). Asserted: no panic, and every refusal is an error located in the file.
//!
//! CI runs 192 cases per property. As a fuzz harness for longer runs:
//! `PROPTEST_CASES=100000 cargo test --release --test properties`.

use std::path::{Path, PathBuf};

use proptest::prelude::*;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

const HOSTILE: [&str; 14] = [
    "nan",
    "1e400",
    "-1e400",
    "-1",
    "0",
    "1e18",
    "18446744073709551616",
    "\"x\"",
    "[]",
    "[[]]",
    "{}",
    "{ a = 1 }",
    "true",
    "\"\"",
];

#[derive(Debug, Clone)]
enum Edit {
    Delete(usize),
    Duplicate(usize),
    Truncate(usize),
    /// Replace the value of the line's `key = value` with HOSTILE[k].
    Value(usize, usize),
    /// Replace a number in the line with HOSTILE[k].
    Number(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        any::<usize>().prop_map(Edit::Duplicate),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), 0..HOSTILE.len()).prop_map(|(l, k)| Edit::Value(l, k)),
        (any::<usize>(), 0..HOSTILE.len()).prop_map(|(l, k)| Edit::Number(l, k)),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for e in edits {
        if lines.is_empty() {
            break;
        }
        let n = lines.len();
        match *e {
            Edit::Delete(i) => {
                lines.remove(i % n);
            }
            Edit::Duplicate(i) => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Edit::Truncate(i) => {
                let l = &mut lines[i % n];
                let cut = (i / n) % (l.len() + 1);
                let cut = (0..=cut)
                    .rev()
                    .find(|c| l.is_char_boundary(*c))
                    .unwrap_or(0);
                l.truncate(cut);
            }
            Edit::Value(i, k) => {
                let l = &mut lines[i % n];
                if let Some(eq) = l.find('=') {
                    l.truncate(eq + 1);
                    l.push(' ');
                    l.push_str(HOSTILE[k]);
                }
            }
            Edit::Number(i, k) => {
                let l = &mut lines[i % n];
                let bytes: Vec<(usize, char)> = l.char_indices().collect();
                if let Some(&(start, _)) = bytes.iter().find(|(_, c)| c.is_ascii_digit()) {
                    let end = l[start..]
                        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                        .map_or(l.len(), |j| start + j);
                    l.replace_range(start..end, HOSTILE[k]);
                }
            }
        }
    }
    lines.join("\n")
}

fn catch<T>(f: impl FnOnce() -> T + std::panic::UnwindSafe) -> Result<T, String> {
    std::panic::catch_unwind(f).map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

fn experiments() -> Vec<(PathBuf, String)> {
    [
        "point_coverage.toml",
        "cart_double_pendulum.toml",
        "quadrotor_dynamics.toml",
    ]
    .iter()
    .map(|f| {
        let p = root().join("examples").join(f);
        let t = std::fs::read_to_string(&p).unwrap();
        (p, t)
    })
    .collect()
}

fn urdfs() -> Vec<(PathBuf, String)> {
    [
        "cart_double_pendulum.urdf",
        "quadrotor.urdf",
        "half_cheetah.urdf",
    ]
    .iter()
    .map(|f| {
        let p = root().join("robots/urdf").join(f);
        let t = std::fs::read_to_string(&p).unwrap();
        (p, t)
    })
    .collect()
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(192),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

#[test]
fn a_closed_loop_whose_eigenvalues_do_not_converge_is_built_at_once_not_hung() {
    // Found by the mutation test below: the quadrotor without `initial_uniform` starts at its
    // exact hover, where nalgebra's unbounded Schur iteration on the sampled closed loop's
    // Jacobian never returned (the build hung for minutes). Now bounded: built, ρ not known.
    let (path, text) = &experiments()[2];
    assert!(path.ends_with("quadrotor_dynamics.toml"));
    let mutated: String = text
        .lines()
        .filter(|l| !l.starts_with("initial_uniform"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(&mutated, text);
    let f = kle3::experiment::ExperimentFile::parse(&mutated, path).unwrap();
    let e = kle3::experiment::Experiment::from_file(f).unwrap();
    let (rho, diverged) = e.closed_loop_radius;
    assert!(!diverged && (rho.is_nan() || rho <= 1.0), "{rho}");
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_experiment_file_is_built_or_refused_with_a_located_error_never_a_panic(
        which in 0usize..3,
        edits in proptest::collection::vec(edit(), 1..6),
    ) {
        let (path, text) = &experiments()[which];
        let mutated = apply(text, &edits);
        let lines = mutated.lines().count().max(1);
        let p: &Path = path;
        let result = catch(|| {
            let mut f = kle3::experiment::ExperimentFile::parse(&mutated, p)?;
            // A mutation may make a valid file of absurd size: keep the build small.
            f.set("run.memory_limit_gib=0.25", &kle3::experiment::SECTIONS)?;
            kle3::experiment::Experiment::from_file(f).map(|_| ())
        });
        match result {
            Err(panic) => prop_assert!(false, "panicked: {panic}\n--- input ---\n{mutated}"),
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                prop_assert!(e.line >= 1 && e.line <= lines + 1, "line {} of {lines}: {e}", e.line);
                prop_assert!(!e.message.is_empty() && e.file.ends_with(".toml"), "{e}");
            }
        }
    }

    #[test]
    fn a_mutated_urdf_is_loaded_or_refused_never_a_panic(
        which in 0usize..3,
        edits in proptest::collection::vec(edit(), 1..6),
    ) {
        let (path, text) = &urdfs()[which];
        let mutated = apply(text, &edits);
        let name = path.display().to_string();
        let result = catch(|| kle3::kle3_robots::urdf::parse_urdf(&mutated, &name).map(|_| ()));
        match result {
            Err(panic) => prop_assert!(false, "panicked: {panic}\n--- input ---\n{mutated}"),
            Ok(Ok(())) => {}
            Ok(Err(e)) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}
