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
/// (per series: the final value's mean, standard deviation and every run's, the time they are
/// taken at, each run's row count, and the smallest and largest value of any run at any time);
/// `relative` subtracts each run's first value (∫v dt from a position). Returns the JSON.
///
/// The runs of a series are averaged row by row, so they must share their time grid: a run
/// whose `t` differs from the first run's at a common row is refused. Runs of different lengths
/// (an interrupted one) are compared over the rows they all have; `t_final` says where that
/// ends. Two series may not share a label (the JSON would keep only one).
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
    for (i, s) in series.iter().enumerate() {
        if series[..i].iter().any(|o| o.label == s.label) {
            return Err(format!(
                "series `{}` is given twice; expected a distinct label per series",
                s.label
            ));
        }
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
            // A text column (`mode`) read as NaN throughout, and a NaN last value made every
            // summary NaN: both were written as results.
            if !v.iter().any(|x| x.is_finite()) {
                return Err(format!(
                    "{}: column `{column}` holds no finite number in any of its {} rows; expected a numeric column",
                    f.display(),
                    v.len()
                ));
            }
            if let Some(last) = v.last().filter(|x| !x.is_finite()) {
                return Err(format!(
                    "{}:{}: `{column}` = {last} at the last row (t = {}); expected a finite final value (the comparison is of the final values)",
                    f.display(),
                    v.len() + 1,
                    t[t.len() - 1]
                ));
            }
            let v0 = if relative {
                v.first().copied().unwrap_or(0.0)
            } else {
                0.0
            };
            let v: Vec<f64> = v.iter().map(|x| x - v0).collect();
            if log {
                // plotters drew values ≤ 0 on the log axis without a word.
                if let Some(k) = v.iter().position(|x| *x <= 0.0) {
                    return Err(format!(
                        "{}:{}: `{column}`{} = {} at t = {}: --log needs positive values",
                        f.display(),
                        k + 2,
                        if relative { " − its first value" } else { "" },
                        v[k],
                        t[k]
                    ));
                }
            }
            runs.push((t, v));
        }
        let n = runs.iter().map(|r| r.0.len()).min().unwrap_or(0);
        if n == 0 {
            return Err(format!("series `{}`: no rows", s.label));
        }
        let t = runs[0].0[..n].to_vec();
        for (r, f) in runs.iter().zip(&s.files).skip(1) {
            // The same grid to a relative 1e-9 (times written with a few digits agree exactly).
            if let Some(k) = (0..n).find(|&k| (r.0[k] - t[k]).abs() > 1e-9 * t[k].abs().max(1.0)) {
                return Err(format!(
                    "{}:{}: t = {} where {} has t = {}; expected the runs of series `{}` on one time grid",
                    f.display(),
                    k + 2,
                    r.0[k],
                    s.files[0].display(),
                    t[k],
                    s.label
                ));
            }
        }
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
                "t_final": t[n - 1],
                "rows_per_run": runs.iter().map(|r| r.0.len()).collect::<Vec<_>>(),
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
    // `series` is a JSON object (its keys sorted); `order` keeps the order they were given.
    let order: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
    let value = json!({
        "title": title,
        "column": column,
        "relative": relative,
        "series": summary,
        "order": order,
    });
    super::outputs::write_atomic(
        &out.with_extension("json"),
        serde_json::to_string_pretty(&value)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    )?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder with one `trajectory.csv` per run (`trial_<i>/`), each given as its rows.
    fn runs(name: &str, rows: &[&str]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kle3-compare-{}-{name}", std::process::id()));
        for (i, r) in rows.iter().enumerate() {
            let d = dir.join(format!("trial_{i}"));
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("trajectory.csv"), format!("t,x\n{r}")).unwrap();
        }
        dir
    }

    fn series(label: &str, dir: &Path) -> Series {
        Series::parse(&format!("{label}={}:trajectory.csv", dir.display())).unwrap()
    }

    #[test]
    fn runs_of_different_lengths_are_compared_over_their_common_rows_and_say_so() {
        let dir = runs("lengths", &["0,1\n1,5\n2,7\n", "0,1\n1,4\n"]);
        let v = compare(
            &dir.join("out"),
            "",
            "x",
            false,
            false,
            &[series("A", &dir)],
        )
        .unwrap();
        let a = &v["series"]["A"];
        assert_eq!(a["final_mean"], 4.5);
        assert_eq!(a["t_final"], 1.0);
        assert_eq!(a["rows_per_run"], json!([3, 2]));
    }

    #[test]
    fn runs_on_different_time_grids_are_refused_not_averaged_row_by_row() {
        let dir = runs("grids", &["0,1\n1,5\n", "0,1\n0.5,4\n"]);
        let e = compare(
            &dir.join("out"),
            "",
            "x",
            false,
            false,
            &[series("G", &dir)],
        )
        .unwrap_err();
        assert!(
            e.contains("trial_1/trajectory.csv:3: t = 0.5")
                && e.contains("expected the runs of series `G` on one time grid"),
            "{e}"
        );
    }

    #[test]
    fn a_text_column_a_nan_final_value_and_values_below_a_log_axis_are_refused() {
        let out = std::env::temp_dir().join(format!("kle3-compare-{}-bad", std::process::id()));
        let cases = [
            (
                "text",
                "0,1,explore\n1,2,explore\n",
                "mode",
                false,
                "column `mode` holds no finite number in any of its 2 rows",
            ),
            (
                "lastnan",
                "0,1,a\n1,nan,a\n",
                "x",
                false,
                ":3: `x` = NaN at the last row (t = 1)",
            ),
            (
                "log",
                "0,1,a\n1,0,a\n",
                "x",
                true,
                ":3: `x` = 0 at t = 1: --log needs positive values",
            ),
        ];
        for (name, rows, column, log, expect) in cases {
            let dir =
                std::env::temp_dir().join(format!("kle3-compare-{}-{name}", std::process::id()));
            let d = dir.join("trial_0");
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("trajectory.csv"), format!("t,x,mode\n{rows}")).unwrap();
            let e = compare(&out, "", column, false, log, &[series("A", &dir)]).unwrap_err();
            assert!(e.contains(expect), "{name}: {e}");
            std::fs::remove_dir_all(&dir).unwrap();
        }
        // NaN before the end (min_delta before the first stored point) is still compared.
        let dir = runs("early-nan", &["0,nan\n1,2\n"]);
        let v = compare(&out, "", "x", false, true, &[series("A", &dir)]).unwrap();
        assert_eq!(v["series"]["A"]["final_mean"], 2.0);
        std::fs::remove_dir_all(&dir).unwrap();
        for ext in ["svg", "json"] {
            let _ = std::fs::remove_file(out.with_extension(ext));
        }
    }

    #[test]
    fn a_label_given_twice_is_refused_not_one_series_dropped_from_the_json() {
        let dir = runs("labels", &["0,1\n1,5\n"]);
        let s = series("A", &dir);
        let e = compare(&dir.join("out"), "", "x", false, false, &[s.clone(), s]).unwrap_err();
        assert_eq!(
            e,
            "series `A` is given twice; expected a distinct label per series"
        );
    }
}
