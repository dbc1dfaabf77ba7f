//! What a run leaves on disk: the config, trajectories, the data set, summary.json and plots.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::json;

use super::build::Experiment;
use super::run::{Report, RunError};

impl Experiment {
    /// The default output folder: `runs/<name>-<UTC time>` (ISO 8601, e.g.
    /// `runs/cart-20261215T081502Z`), not yet created: [`reserve_out`] creates it exclusively
    /// (adding `-2`, `-3`, … when a run started in the same second holds the name).
    pub fn default_out(&self) -> PathBuf {
        let name = self.run.name.clone().unwrap_or_else(|| {
            self.file
                .path
                .file_stem()
                .map_or("experiment".into(), |s| s.to_string_lossy().into_owned())
        });
        PathBuf::from("runs").join(format!("{name}-{}", iso_now()))
    }

    /// Writes config.toml, trajectory.csv (trial 0's KL-E3 run), `baseline_<label>.csv` (trial 0's
    /// run of each baseline), dataset.csv, the SVG plots of trial 0, the same for every trial in
    /// `trial_NN/` when there are several, curves.csv, comparison.svg, curves.svg, summary.json
    /// and report.html.
    ///
    /// Every file is written into a staging folder inside `out` and then renamed into place, so
    /// a reader never sees half a file.
    ///
    /// Returns the files (paths relative to `out`) that an earlier run left in `out` (it held a
    /// `summary.json`) and this one did not rewrite — e.g. `trial_09/` after a run with fewer
    /// trials. They are left as they were; the caller tells the user (`kle3 run` does).
    pub fn write_outputs(&self, report: &Report, out: &Path) -> Result<Vec<PathBuf>, RunError> {
        let io_err = |p: &Path, e: std::io::Error| RunError::Io {
            path: p.display().to_string(),
            message: e.to_string(),
        };
        std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
        let stage = out.join(format!(".writing-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&stage);
        let earlier = match out.join("summary.json").is_file() {
            true => files_under(out, Path::new("")).map_err(|e| io_err(out, e))?,
            false => Vec::new(),
        };
        let written = self.write_outputs_into(report, &stage);
        let mut stale = Vec::new();
        if written.is_ok() {
            let new = files_under(&stage, Path::new("")).map_err(|e| io_err(&stage, e))?;
            stale = earlier.into_iter().filter(|f| !new.contains(f)).collect();
            move_into(&stage, out).map_err(|e| io_err(out, e))?;
        }
        let _ = std::fs::remove_dir_all(&stage);
        written.map(|()| stale)
    }

    fn write_outputs_into(&self, report: &Report, out: &Path) -> Result<(), RunError> {
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |e: std::io::Error| RunError::Io {
                path: path.clone(),
                message: e.to_string(),
            }
        };
        std::fs::create_dir_all(out).map_err(io(out))?;
        std::fs::write(
            out.join("config.toml"),
            format!(
                "# resolved from {}\n{}{}",
                self.file.path.display(),
                self.file
                    .overrides
                    .iter()
                    .map(|o| format!("# with --set {o} (overrides the file below)\n"))
                    .collect::<String>(),
                self.file.text
            ),
        )
        .map_err(io(out))?;
        let dims = self.world()?.0.dims().clone();
        // Trial 0's files at the top (the README's promise), every trial's in trial_NN/ when
        // there are several.
        self.write_trial_files(report, 0, out, &dims)?;
        if report.trials.len() > 1 {
            for k in 0..report.trials.len() {
                let dir = out.join(format!("trial_{k:02}"));
                std::fs::create_dir_all(&dir).map_err(io(&dir))?;
                self.write_trial_files(report, k, &dir, &dims)?;
            }
        }
        let plot_err = |message| RunError::Io {
            path: out.display().to_string(),
            message,
        };
        // Coverage and RMSE (when there is one) of every run, over the trials.
        let agg = report.aggregate();
        let rows: Vec<(String, Vec<crate::plots::MetricStats>)> = report
            .labels()
            .into_iter()
            .map(|l| {
                let metrics = [
                    "kl_divergence",
                    "ergodic_metric",
                    "visited_fraction",
                    "rmse",
                ]
                .iter()
                .filter(|m| agg[&l][**m].is_object())
                .map(|m| {
                    let v = &agg[&l][*m];
                    let mean = v["mean"].as_f64().unwrap_or(f64::NAN);
                    let ci = v["ci95"].as_f64().unwrap_or(0.0);
                    (m.to_string(), mean - ci, mean, mean + ci)
                })
                .collect();
                (l, metrics)
            })
            .collect();
        crate::plots::comparison_plot(&out.join("comparison.svg"), &rows).map_err(plot_err)?;
        self.write_curves(report, out)?;
        let summary = json!({
            "experiment": self.file.path.display().to_string(),
            "kle3_version": kle3_core::VERSION,
            "trials": report.trials.iter().map(|t| json!({
                "kl_e3": t.kl_e3.summary,
                "baselines": t.baselines.iter().map(|(l, r)| (l.clone(), r.summary.clone())).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
            "aggregate": report.aggregate(),
            "state_limits": self.state_limits.iter().map(|(_, n, lo, hi)| (n.clone(), json!([lo, hi]))).collect::<serde_json::Map<_, _>>(),
            "wall_seconds": report.wall_seconds,
            "interrupted": report.interrupted_runs(),
        });
        std::fs::write(
            out.join("summary.json"),
            serde_json::to_string_pretty(&summary).expect("serialisable"),
        )
        .map_err(io(out))?;
        let html = super::report::html(self, report, out);
        std::fs::write(out.join("report.html"), html).map_err(io(out))?;
        Ok(())
    }
}

impl Experiment {
    /// curves.csv (every trial's learning curves, every run) and, with a learner, curves.svg
    /// (the four panels with their 95 % bands across trials).
    fn write_curves(&self, report: &Report, out: &Path) -> Result<(), RunError> {
        use super::curves::METRICS;
        let path = out.join("curves.csv");
        let io = |e: std::io::Error| RunError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io)?);
        writeln!(w, "run,trial,t,{}", METRICS.join(",")).map_err(io)?;
        for (k, trial) in report.trials.iter().enumerate() {
            let runs = std::iter::once(("kl_e3", &trial.kl_e3))
                .chain(trial.baselines.iter().map(|(l, r)| (l.as_str(), r)));
            for (label, run) in runs {
                let c = &run.curves;
                for (j, t) in c.t.iter().enumerate() {
                    let vals: Vec<String> =
                        c.values.iter().map(|v| format!("{:.6e}", v[j])).collect();
                    writeln!(w, "{label},{k},{t:.4},{}", vals.join(",")).map_err(io)?;
                }
            }
        }
        w.flush().map_err(io)?;
        if self.learner.is_none() {
            return Ok(());
        }
        let agg = report.aggregate();
        let f = |v: &serde_json::Value| -> Vec<f64> {
            v.as_array()
                .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                .unwrap_or_default()
        };
        let titles = [
            (
                "(a) model error",
                "mean ‖f̂ − f‖₂ [measurement units]",
                false,
            ),
            (
                "(b) smallest importance in the data set",
                "min δᵢ [kernel units]",
                true,
            ),
            ("(c) MIG at the chosen τ", "MIG(τ) = ∂J/∂λ [1/s]", false),
            ("(d) exploration window λ", "λ [s]", false),
        ];
        let panels: Vec<(String, String, bool, Vec<crate::plots::BandCurve>)> = titles
            .iter()
            .zip(METRICS)
            .map(|((title, y, log), m)| {
                let curves = report
                    .labels()
                    .into_iter()
                    .filter(|l| !(l != "kl_e3" && (m == "mig" || m == "lambda")))
                    .map(|l| {
                        let c = &agg[&l]["curves"];
                        (
                            l.clone(),
                            f(&c["t"]),
                            f(&c[m]["mean"]),
                            f(&c[m]["ci95_low"]),
                            f(&c[m]["ci95_high"]),
                        )
                    })
                    .collect();
                (title.to_string(), y.to_string(), *log, curves)
            })
            .collect();
        crate::plots::learning_curves_plot(&out.join("curves.svg"), &panels, report.trials.len())
            .map_err(|message| RunError::Io {
                path: out.display().to_string(),
                message,
            })
    }
}

impl Experiment {
    /// One trial's trajectories (`trajectory.csv`, `baseline_<label>.csv`), its KL-E3 data set
    /// and its plots, into `dir`.
    fn write_trial_files(
        &self,
        report: &Report,
        k: usize,
        dir: &Path,
        dims: &kle3_core::Dims,
    ) -> Result<(), RunError> {
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |e: std::io::Error| RunError::Io {
                path: path.clone(),
                message: e.to_string(),
            }
        };
        let trial = &report.trials[k];
        let a = &trial.kl_e3;
        let files = std::iter::once(("trajectory.csv".to_string(), a)).chain(
            trial
                .baselines
                .iter()
                .map(|(l, r)| (format!("baseline_{l}.csv"), r)),
        );
        for (name, r) in files {
            let path = dir.join(name);
            let mut w = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io(&path))?);
            writeln!(
                w,
                "t,{},{},mode,V,MIG,tau,lambda,beta,bound,min_delta",
                dims.state_names.join(","),
                dims.control_names.join(",")
            )
            .map_err(io(&path))?;
            for rec in &r.records {
                let xs: Vec<String> = rec.x.iter().map(|v| format!("{v:.6e}")).collect();
                let us: Vec<String> = rec.u.iter().map(|v| format!("{v:.6e}")).collect();
                writeln!(
                    w,
                    "{:.4},{},{},{},{:.6e},{:.6e},{:.4},{:.4},{:.6e},{:.6e},{:.6e}",
                    rec.t,
                    xs.join(","),
                    us.join(","),
                    rec.mode.as_str(),
                    rec.v,
                    rec.mig,
                    rec.tau,
                    rec.lambda,
                    rec.beta,
                    rec.bound,
                    rec.min_delta
                )
                .map_err(io(&path))?;
            }
            w.flush().map_err(io(&path))?;
        }
        std::fs::write(dir.join("dataset.csv"), &a.dataset_csv).map_err(io(dir))?;
        // The learners as planning models (`[model] type = "gp"`): learned_model.json (KL-E3),
        // learned_model_<label>.json (each baseline's).
        let models = std::iter::once(("learned_model.json".to_string(), a)).chain(
            trial
                .baselines
                .iter()
                .map(|(l, r)| (format!("learned_model_{l}.json"), r)),
        );
        for (name, r) in models {
            if let Some(json) = &r.learned_model {
                std::fs::write(dir.join(name), json).map_err(io(dir))?;
            }
        }
        let plot_err = |message| RunError::Io {
            path: dir.display().to_string(),
            message,
        };
        let c0 = &self.coverage.domain[0];
        let comp = dims
            .state_names
            .iter()
            .position(|n| *n == c0.name)
            .unwrap_or(usize::MAX);
        let unit = dims.state_units.get(comp).map_or("", |u| u.as_str());
        let view = crate::plots::CoverageView {
            component: comp,
            lower: c0.lower,
            upper: c0.upper,
            name: &c0.name,
            unit,
            target: a.target_1d.clone(),
        };
        crate::plots::write_plots(dir, &a.records, dims, &view).map_err(plot_err)?;
        // The learned shape of every run: shape.svg (KL-E3), shape_<label>.svg.
        let shapes = std::iter::once(("shape.svg".to_string(), "KL-E3", a)).chain(
            trial
                .baselines
                .iter()
                .map(|(l, r)| (format!("shape_{l}.svg"), l.as_str(), r)),
        );
        for (file, label, r) in shapes {
            if let Some((curve, pts)) = &r.shape {
                crate::plots::shape_plot(&dir.join(file), curve, pts, &c0.name, label)
                    .map_err(plot_err)?;
            }
        }
        Ok(())
    }
}

/// The note `kle3 run` prints for the files [`Experiment::write_outputs`] found left by an
/// earlier run in `out` (`stale`, relative to it), named per top-level entry (`trial_05/`, not
/// each of its files); `None` when there are none.
pub fn stale_note(out: &Path, stale: &[PathBuf]) -> Option<String> {
    if stale.is_empty() {
        return None;
    }
    let mut entries: Vec<String> = stale
        .iter()
        .map(|p| {
            let mut c = p.components();
            let first = c.next().map_or(String::new(), |f| {
                f.as_os_str().to_string_lossy().into_owned()
            });
            match c.next() {
                Some(_) => format!("{first}/"),
                None => first,
            }
        })
        .collect();
    entries.dedup();
    let shown: Vec<&str> = entries.iter().take(8).map(String::as_str).collect();
    Some(format!(
        "{} held an earlier run's results; {} of its files were not rewritten by this run and are left as they were: {}{} (remove them, or give a fresh --out)",
        out.display(),
        stale.len(),
        shown.join(", "),
        if entries.len() > shown.len() { ", …" } else { "" }
    ))
}

/// Every file below `dir` (not hidden: staging folders start with a dot), as paths relative to
/// it prefixed with `rel`, sorted.
fn files_under(dir: &Path, rel: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let path = rel.join(&name);
        if entry.file_type()?.is_dir() {
            files.extend(files_under(&entry.path(), &path)?);
        } else {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// Renames every file under `from` to the same place under `to` (folders created as needed).
fn move_into(from: &Path, to: &Path) -> std::io::Result<()> {
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            std::fs::create_dir_all(&target)?;
            move_into(&entry.path(), &target)?;
        } else {
            std::fs::rename(entry.path(), &target)?;
        }
    }
    Ok(())
}

/// The current UTC time as `YYYYMMDDTHHMMSSZ` (civil date from days since 1970, Hinnant's
/// algorithm).
pub fn iso_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Creates the output folder before anything is simulated. A default folder is created
/// exclusively (`-2`, `-3`, … appended while the name is taken, so concurrent runs never share
/// one); a folder given with `--out` may exist. Either way a probe file is written and removed,
/// so an unwritable folder is an error now, not after the simulation. Returns the folder.
pub fn reserve_out(out: &Path, exclusive: bool) -> Result<PathBuf, RunError> {
    let io_err = |p: &Path, e: std::io::Error| RunError::Io {
        path: p.display().to_string(),
        message: e.to_string(),
    };
    let dir = if exclusive {
        let parent = out.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
        let mut k = 1;
        loop {
            let candidate = if k == 1 {
                out.to_path_buf()
            } else {
                PathBuf::from(format!("{}-{k}", out.display()))
            };
            match std::fs::create_dir(&candidate) {
                Ok(()) => break candidate,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 10_000 => k += 1,
                Err(e) => return Err(io_err(&candidate, e)),
            }
        }
    } else {
        std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
        out.to_path_buf()
    };
    let probe = dir.join(format!(".probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| io_err(&dir, e))?;
    std::fs::remove_file(&probe).map_err(|e| io_err(&dir, e))?;
    Ok(dir)
}

/// The temporary file beside `path` that [`write_atomic`] and [`AtomicFile`] write first.
fn temporary_beside(path: &Path) -> PathBuf {
    path.with_extension(format!(
        "{}.tmp{}",
        path.extension()
            .map_or(String::new(), |e| e.to_string_lossy().into_owned()),
        std::process::id()
    ))
}

/// Writes `bytes` to a temporary file beside `path` and renames it: a reader never sees half a
/// file, and a failed write (a full disk) leaves neither `path` changed nor the temporary file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let tmp = temporary_beside(path);
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| format!("{}: {e}", path.display()))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display())));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// A file written line by line (a trajectory as it is simulated) into a temporary file beside
/// its path, renamed onto the path by [`Self::finish`]: a failed or interrupted write (a full
/// disk, an error in the simulation) leaves no half file at the path, and dropping it
/// unfinished removes the temporary file.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Creates the temporary file for `path` (its folder must exist).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let tmp = temporary_beside(path);
        let file = std::fs::File::create(&tmp)?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            writer: Some(std::io::BufWriter::new(file)),
        })
    }

    /// The path the file will have.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes and renames the file onto its path.
    pub fn finish(mut self) -> std::io::Result<()> {
        let mut w = self.writer.take().expect("finish is called once");
        let done = w
            .flush()
            .and_then(|()| std::fs::rename(&self.tmp, &self.path));
        if done.is_err() {
            drop(w);
            let _ = std::fs::remove_file(&self.tmp);
        }
        done
    }
}

impl std::io::Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.as_mut().expect("not finished").write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.as_mut().expect("not finished").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("kle3-outputs-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_unfinished_streamed_file_leaves_neither_a_half_file_nor_its_temporary() {
        // `kle3 demo` on a full disk left a truncated trajectory.csv, `kle3 train` a
        // dataset.csv.tmp<pid> of 196 KB.
        let d = scratch("stream");
        let path = d.join("trajectory.csv");
        let mut w = AtomicFile::create(&path).unwrap();
        writeln!(w, "t,x").unwrap();
        assert!(!path.exists(), "visible before finish");
        drop(w);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "a file was left");
        let mut w = AtomicFile::create(&path).unwrap();
        writeln!(w, "t,x\n0,1").unwrap();
        w.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "t,x\n0,1\n");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_atomic_write_removes_its_temporary_file() {
        // The rename fails (the path is a non-empty folder): the error names the path and the
        // temporary file is gone.
        let d = scratch("atomic");
        let path = d.join("summary.json");
        std::fs::create_dir_all(path.join("inside")).unwrap();
        let e = write_atomic(&path, b"{}").unwrap_err();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(left, vec![path.clone()], "{left:?}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
