//! `kle3 compare`: one column of several runs' trajectories, mean ± standard deviation over the
//! runs of each series, as an SVG figure and a JSON summary.

use std::path::{Path, PathBuf};

use serde_json::json;

/// One series: a label and the CSV files of its runs (one per trial).
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend label.
    pub label: String,
    /// The trajectory files.
    pub files: Vec<PathBuf>,
}

impl Series {
    /// `LABEL=DIR:FILE`: DIR/trial_*/FILE when DIR has trial folders, else DIR/FILE.
    pub fn parse(spec: &str) -> Result<Self, String> {
        let (label, rest) = spec
            .split_once('=')
            .ok_or_else(|| format!("series `{spec}`: expected LABEL=DIR:FILE"))?;
        let (dir, file) = rest
            .rsplit_once(':')
            .ok_or_else(|| format!("series `{spec}`: expected LABEL=DIR:FILE"))?;
        let dir = Path::new(dir);
        let mut trials: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| format!("series `{label}`: {}: {e}", dir.display()))?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| {
                p.is_dir()
                    && p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("trial_"))
            })
            .map(|p| p.join(file))
            .collect();
        trials.sort();
        if trials.is_empty() {
            trials.push(dir.join(file));
        }
        Ok(Self {
            label: label.to_string(),
            files: trials,
        })
    }
}

/// Reads `column` (and `t`) of every file of every series; writes `<out>.svg` and `<out>.json`
/// (per series: the final value's mean, standard deviation and every run's, and the smallest
/// and largest value of any run at any time); `relative`
/// subtracts each run's first value (∫v dt from a position). Returns the JSON.
pub fn compare(
    out: &Path,
    title: &str,
    column: &str,
    relative: bool,
    log: bool,
    series: &[Series],
) -> Result<serde_json::Value, String> {
    let mut curves = Vec::new();
    let mut summary = serde_json::Map::new();
    for s in series {
        let mut runs: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for f in &s.files {
            let (h, rows) = super::csv::read_csv(f)?;
            let find = |c: &str| {
                h.iter().position(|x| x == c).ok_or_else(|| {
                    format!(
                        "{}: no column `{c}` (columns: {})",
                        f.display(),
                        h.join(", ")
                    )
                })
            };
            let (it, iv) = (find("t")?, find(column)?);
            // The column may hold NaN (e.g. min_delta before the first stored point); t may not.
            if let Some(k) = rows.iter().position(|r| !r[it].is_finite()) {
                return Err(format!(
                    "{}:{}: `t` is not a finite number",
                    f.display(),
                    k + 2
                ));
            }
            let (t, v): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r[it], r[iv])).unzip();
            let v0 = if relative {
                v.first().copied().unwrap_or(0.0)
            } else {
                0.0
            };
            runs.push((t, v.iter().map(|x| x - v0).collect()));
        }
        let n = runs.iter().map(|r| r.0.len()).min().unwrap_or(0);
        if n == 0 {
            return Err(format!("series `{}`: no rows", s.label));
        }
        let t = runs[0].0[..n].to_vec();
        let k = runs.len() as f64;
        let mean: Vec<f64> = (0..n)
            .map(|i| runs.iter().map(|r| r.1[i]).sum::<f64>() / k)
            .collect();
        let std: Vec<f64> = (0..n)
            .map(|i| {
                if runs.len() < 2 {
                    return 0.0;
                }
                (runs.iter().map(|r| (r.1[i] - mean[i]).powi(2)).sum::<f64>() / (k - 1.0)).sqrt()
            })
            .collect();
        let finals: Vec<f64> = runs.iter().map(|r| r.1[n - 1]).collect();
        let (lo_all, hi_all) = runs
            .iter()
            .flat_map(|r| r.1.iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        summary.insert(
            s.label.clone(),
            json!({
                "runs": runs.len(),
                "final_mean": mean[n - 1],
                "final_std": std[n - 1],
                "final_per_run": finals,
                "min": lo_all,
                "max": hi_all,
                "files": s.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            }),
        );
        let lo = mean.iter().zip(&std).map(|(m, s)| m - s).collect();
        let hi = mean.iter().zip(&std).map(|(m, s)| m + s).collect();
        curves.push((s.label.clone(), t, mean, lo, hi));
    }
    let runs = series.iter().map(|s| s.files.len()).max().unwrap_or(0);
    let ylabel = if relative {
        format!("{column}(t) − {column}(0)")
    } else {
        column.to_string()
    };
    let svg = out.with_extension("svg");
    crate::plots::band_panels(
        &svg,
        &[(title.to_string(), ylabel, log, curves)],
        runs,
        "t [s]",
        "±1 std",
    )
    .map_err(|e| format!("{}: {e}", svg.display()))?;
    let value =
        json!({ "title": title, "column": column, "relative": relative, "series": summary });
    super::outputs::write_atomic(
        &out.with_extension("json"),
        serde_json::to_string_pretty(&value)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    )?;
    Ok(value)
}
