//! `report.html`: one self-contained page per run folder — the summary tables, every figure
//! inline (SVG, no external file, script or font), the configuration — that opens in any
//! browser without a network.

use std::path::Path;

use super::build::Experiment;
use super::run::Report;

/// The figures of a run folder, in the page's order: (file, caption).
pub const FIGURES: [(&str, &str); 12] = [
    (
        "comparison.svg",
        "Every run's metrics: mean over trials with the 95 % interval of the mean",
    ),
    (
        "curves.svg",
        "Learning curves over time: mean over trials with 95 % bands",
    ),
    (
        "states.svg",
        "Trial 0, KL-E3: every state, exploration windows shaded",
    ),
    ("controls.svg", "Trial 0, KL-E3: the controls applied"),
    (
        "lyapunov.svg",
        "Trial 0, KL-E3: V(x(t)) with each window's bound V(τ) + βλ",
    ),
    (
        "mig_lambda.svg",
        "Trial 0, KL-E3: MIG(τ) and λ of each planning cycle",
    ),
    (
        "importance.svg",
        "Trial 0, KL-E3: the smallest importance in the data set",
    ),
    (
        "coverage.svg",
        "Trial 0, KL-E3: visits of the search domain against the target",
    ),
    ("shape.svg", "Trial 0, KL-E3: the learned shape"),
    (
        "shape_policy_only.svg",
        "Trial 0, the policy alone: the learned shape",
    ),
    (
        "shape_matched_noise.svg",
        "Trial 0, matched noise: the learned shape",
    ),
    ("shape_noise.svg", "Trial 0, noise: the learned shape"),
];

/// Escapes text for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// An SVG file's markup for inlining (without an XML declaration), if it exists.
fn inline_svg(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let start = text.find("<svg")?;
    Some(text[start..].to_string())
}

/// The page for the run folder `out` (figures already written there).
pub fn html(exp: &Experiment, report: &Report, out: &Path) -> String {
    let mut h = String::new();
    let name = exp
        .file()
        .path
        .file_stem()
        .map_or("experiment".into(), |s| s.to_string_lossy().into_owned());
    h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
    h += &format!("<title>kle3 report: {}</title>\n", esc(&name));
    h += "<style>body{font-family:sans-serif;max-width:1150px;margin:2em auto;padding:0 1em}\
          pre{background:#f6f6f6;padding:1em;overflow-x:auto;font-size:13px}\
          figure{margin:2em 0}figcaption{font-weight:bold;margin-bottom:.5em}\
          svg{max-width:100%;height:auto}table{border-collapse:collapse}\
          td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}</style>\n</head>\n<body>\n";
    h += &format!(
        "<h1>kle3 report: {}</h1>\n<p>{} trial(s), {:.2} s wall, kle3-core {}.</p>\n",
        esc(&name),
        report.trials.len(),
        report.wall_seconds,
        esc(kle3_core::VERSION)
    );
    if let Some(n) = report.interrupted_runs() {
        h += &format!("<p><strong>Interrupted:</strong> {}</p>\n", esc(&n));
    }
    h += "<h2>Summary</h2>\n<pre>";
    h += &esc(&report.table());
    h += "</pre>\n";
    // Every aggregated number, per run, as a table.
    let agg = report.aggregate();
    h += "<h2>Aggregate over trials</h2>\n<table>\n<tr><th>run</th><th>quantity</th><th>mean</th><th>95 % ±</th><th>min</th><th>max</th></tr>\n";
    for label in report.labels() {
        if let Some(obj) = agg[&label].as_object() {
            let rows = obj.iter().chain(
                obj.get("learning")
                    .and_then(|l| l.as_object())
                    .into_iter()
                    .flatten(),
            );
            for (k, v) in rows {
                if v.get("mean").is_none() {
                    continue;
                }
                let f = |key: &str| v[key].as_f64().map_or("—".into(), |x| format!("{x:.4e}"));
                h += &format!(
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
                    esc(&label),
                    esc(k),
                    f("mean"),
                    f("ci95"),
                    f("min"),
                    f("max")
                );
            }
        }
    }
    h += "</table>\n<h2>Figures</h2>\n";
    for (file, caption) in FIGURES {
        if let Some(svg) = inline_svg(&out.join(file)) {
            h += &format!(
                "<figure id=\"{}\">\n<figcaption>{}</figcaption>\n{}\n</figure>\n",
                esc(file),
                esc(caption),
                svg
            );
        }
    }
    h += "<h2>Configuration</h2>\n<pre>";
    h += &esc(&exp.file().text);
    h += "</pre>\n</body>\n</html>\n";
    h
}
