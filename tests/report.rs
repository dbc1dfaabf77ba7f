//! The outputs a reader looks at: report.html is one well-formed, self-contained page with
//! every figure the run wrote inline; every trial has its own files; plots carry units.

use kle3::experiment::report::FIGURES;
use kle3::experiment::Experiment;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Checks that the tags of `html` nest (void and self-closing elements aside) and returns the
/// count of each opened element.
fn check_nesting(html: &str) -> std::collections::BTreeMap<String, usize> {
    let void = ["meta", "br", "hr", "img", "input", "link", "!doctype"];
    let mut stack: Vec<String> = Vec::new();
    let mut count = std::collections::BTreeMap::new();
    let mut rest = html;
    while let Some(i) = rest.find('<') {
        rest = &rest[i + 1..];
        let end = rest.find('>').expect("an unclosed tag");
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if tag.starts_with("!--") || tag.starts_with('?') {
            continue;
        }
        let self_closing = tag.ends_with('/');
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '/' && *c != '>')
            .collect::<String>()
            .to_lowercase();
        if let Some(closing) = tag.strip_prefix('/') {
            let closing: String = closing.trim().to_lowercase();
            let open = stack
                .pop()
                .unwrap_or_else(|| panic!("</{closing}> closes nothing"));
            assert_eq!(open, closing, "<{open}> closed by </{closing}>");
        } else if !self_closing && !void.contains(&name.as_str()) {
            *count.entry(name.clone()).or_insert(0) += 1;
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    count
}

#[test]
fn the_report_is_well_formed_self_contained_and_has_every_figure() {
    let exp = Experiment::load(&root().join("examples/cart_double_pendulum.toml")).unwrap();
    let text = exp.file().text.replace("duration = 20.0", "duration = 3.0");
    let exp = Experiment::from_file(
        kle3::experiment::ExperimentFile::parse(&text, &root().join("examples/cdp_report.toml"))
            .unwrap(),
    )
    .unwrap();
    let report = exp.run(Some(2), Some(0)).unwrap();
    let out = std::env::temp_dir().join(format!("kle3-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    exp.write_outputs(&report, &out).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let count = check_nesting(&html);
    assert_eq!(count["html"], 1);
    assert_eq!(count["body"], 1);
    // Every figure written to the folder is inline, and nothing is fetched from elsewhere.
    let written: Vec<&str> = FIGURES
        .iter()
        .map(|f| f.0)
        .filter(|f| out.join(f).exists())
        .collect();
    for f in [
        "comparison.svg",
        "curves.svg",
        "states.svg",
        "lyapunov.svg",
        "coverage.svg",
        "shape.svg",
    ] {
        assert!(written.contains(&f), "{f} not written");
    }
    for f in &written {
        assert!(
            html.contains(&format!("<figure id=\"{f}\">")),
            "{f} not in the report"
        );
    }
    assert_eq!(count["svg"], written.len());
    assert!(!html.contains("src=") && !html.contains("<link") && !html.contains("<script"));
    assert!(
        html.contains("KL(p‖q)") && html.contains("[run]"),
        "tables and config"
    );
    // Every trial's files.
    for k in 0..2 {
        for f in [
            "trajectory.csv",
            "baseline_policy_only.csv",
            "dataset.csv",
            "states.svg",
            "lyapunov.svg",
        ] {
            assert!(
                out.join(format!("trial_{k:02}")).join(f).exists(),
                "trial_{k:02}/{f}"
            );
        }
    }
    // All six states, each with its unit.
    let states = std::fs::read_to_string(out.join("states.svg")).unwrap();
    for label in [
        "cart_slider [m]",
        "pole1_hinge [rad]",
        "pole2_hinge [rad]",
        "cart_slider_dot [m/s]",
        "pole1_hinge_dot [rad/s]",
        "pole2_hinge_dot [rad/s]",
    ] {
        assert!(states.contains(label), "states.svg lacks {label}");
    }
    std::fs::remove_dir_all(&out).ok();
}
