//! What a run measured: its summary (coverage of the search domain, the learned shape and its
//! RMSE, effort, V, the certificate check, the learner's data set), and the aggregate over trials.

use kle3_core::explore::Component;
use kle3_core::Vector;
use serde_json::json;

use super::build::{Experiment, Trial};
use super::certificate::CertificateCheck;
use super::run::{Report, RunError};
use super::trial::{RunKind, RunResult, RunTally, StepRecord};

impl Experiment {
    /// The run's summary and outputs from its records and totals.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn summarize(
        &self,
        trial: usize,
        seed: u64,
        kind: RunKind<'_>,
        tr: &Trial,
        records: Vec<StepRecord>,
        comps: &[Component],
        tally: RunTally,
        check: &CertificateCheck,
    ) -> Result<RunResult, RunError> {
        let steps = self.steps();
        let ran = records.len().max(1) as f64;
        let mean_effort: Vec<f64> = tally.sum_abs_u.iter().map(|v| v / ran).collect();
        let mean_perturbation: Vec<f64> = tally.sum_abs_du.iter().map(|v| v / ran).collect();
        // The grid of the first domain component (for the shape curve).
        let c0 = &self.coverage.domain[0];
        let grid: Vec<f64> = (0..201)
            .map(|k| c0.lower + (c0.upper - c0.lower) * k as f64 / 200.0)
            .collect();
        // For a shape measurement over the learner's only input: the true shape, the learner's
        // mean and std over the domain, and the RMSE of the mean.
        let shape_curve = match (
            self.measurement.as_ref().and_then(|m| m.shape_component()),
            &tr.learner,
        ) {
            (Some(component), Some(g)) if comps == [Component::State(component)] => {
                let m = self.measurement.as_ref().expect("a shape measurement");
                Some(
                    grid.iter()
                        .map(|s| {
                            let p = g.predict(&Vector::from_element(1, *s));
                            [
                                *s,
                                m.shape_height(*s),
                                p.mean[0],
                                p.variance[0].max(0.0).sqrt(),
                            ]
                        })
                        .collect::<Vec<[f64; 4]>>(),
                )
            }
            _ => None,
        };
        let rmse = shape_curve.as_ref().map(|c| {
            (c.iter().map(|r| (r[2] - r[1]).powi(2)).sum::<f64>() / c.len() as f64).sqrt()
        });
        let max_v = records
            .iter()
            .map(|r| r.v)
            .fold(f64::NEG_INFINITY, f64::max);
        let mut dataset_csv = Vec::new();
        let stored = tr.learner.as_ref().map(|g| g.stored());
        if let (Some(g), Some(spec)) = (&tr.learner, &self.learner) {
            g.write_dataset_csv(&mut dataset_csv, &spec.inputs)
                .map_err(|e| RunError::Io {
                    path: "dataset".into(),
                    message: e.to_string(),
                })?;
        }
        // Name the outputs as the measurement does (`<state>_rate`), so that a run's data set
        // is a data set `[model] type = "least_squares"` can fit.
        if let (Some(m), Ok(text)) = (&self.measurement, std::str::from_utf8(&dataset_csv)) {
            let names = m.output_names(tr.world.dims());
            if let Some((header, rest)) = text.split_once('\n') {
                let header: Vec<String> = header
                    .split(',')
                    .map(|c| {
                        c.strip_prefix('y')
                            .and_then(|i| i.parse::<usize>().ok())
                            .and_then(|i| names.get(i).cloned())
                            .unwrap_or_else(|| c.to_string())
                    })
                    .collect();
                dataset_csv = format!("{}\n{rest}", header.join(",")).into_bytes();
            }
        }
        let learned_model = match (&tr.learner, &self.learner, &self.measurement) {
            (Some(g), Some(spec), Some(m)) => {
                g.save_json(&spec.inputs, &m.output_names(tr.world.dims()))
            }
            _ => None,
        };
        let names = &tr.world.dims().state_names;
        let max_abs_state: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .zip(&tally.max_abs_x)
            .map(|(n, v)| (n.clone(), json!(v)))
            .collect();
        let limits_held = (!self.state_limits.is_empty()).then(|| {
            self.state_limits
                .iter()
                .all(|&(i, _, lo, hi)| lo <= tally.min_x[i] && tally.max_x[i] <= hi)
        });
        let state_range: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), json!([tally.min_x[i], tally.max_x[i]])))
            .collect();
        let label = match kind {
            RunKind::Explore => "kl_e3".to_string(),
            RunKind::Baseline(b, _) => self
                .baselines
                .iter()
                .find(|(_, x)| std::ptr::eq(x, b))
                .map_or("baseline".into(), |(l, _)| l.clone()),
        };
        // Planning cycles that fell back to μ on an invalid value (a measure's NaN, a model's
        // non-finite rollout or adjoint): none in a healthy run.
        let fallbacks = json!({
            "invalid_importance": tally.fallbacks[0],
            "non_finite_objective": tally.fallbacks[1],
            "non_finite_adjoint": tally.fallbacks[2],
        });
        let first_fallback = tally
            .first_fallback
            .as_ref()
            .map(|(t, why)| json!({ "t": t, "why": why }));
        let summary = json!({
            "trial": trial, "seed": seed, "mode": label,
            "steps": steps, "steps_run": records.len(), "windows": tally.windows, "max_bound": tally.max_bound, "max_v": max_v,
            "final_v": records.last().map_or(f64::NAN, |r| r.v),
            "rmse": rmse,
            "mean_effort": mean_effort,
            "mean_perturbation": mean_perturbation,
            "max_abs_state": max_abs_state,
            "state_limits_held": limits_held,
            "state_range": state_range,
            "dataset_size": stored.as_ref().map_or(0, |s| s.0.len()),
            "min_stored_delta": tr.learner.as_ref().and_then(|g| g.min_stored_novelty()),
            "learner_errors": tally.learner_errors,
            "learner_added": tally.learner_outcomes[0],
            "learner_replaced": tally.learner_outcomes[1],
            "learner_discarded": tally.learner_outcomes[2],
            "learner_first_error": tally.learner_first_error,
            "wall_seconds": tally.wall,
            "interrupted": tally.interrupted,
            "diverged_at": tally.diverged,
            "bound_certified_on": self.model_kind(),
            "windows_cut_by_guard": tr.controller.windows_cut(),
            "windows_refused_by_limits": tr.controller.windows_refused_by_limits(),
            "limits_in_planning": self.explore_within.iter().cloned().chain(tr.world.state_limits())
                .map(|(i, lo, hi)| json!({ "state": names[i], "lower": lo, "upper": hi }))
                .collect::<Vec<_>>(),
            "bound_held_with_model_counterfactual": check.violations_model == 0,
            "bound_held_on_world": check.violations == 0,
            "bound_violations_on_world": check.violations,
            "worst_rise_over_bound_on_world": check.worst_ratio,
            "worst_rise_minus_bound_on_world": if check.worst_overshoot.is_finite() { json!(check.worst_overshoot) } else { serde_json::Value::Null },
            // Per window: what is certified (βλ, on the planning model) next to what is measured.
            "window_certificates": check.windows.iter().map(|w| json!({
                "tau": w.tau, "bound": w.bound,
                "rise_on_model": finite(w.rise_model), "rise_on_world": finite(w.rise_world),
            })).collect::<Vec<_>>(),
            "windows_within_bound_on_model": check.windows.iter().filter(|w| w.rise_model <= w.bound * (1.0 + 1e-9) + 1e-12).count(),
            "windows_within_bound_on_world": check.windows.iter().filter(|w| w.rise_world <= w.bound * (1.0 + 1e-9) + 1e-12).count(),
            "windows_checked": check.windows.len(),
        });
        let mut summary = summary;
        summary["planning_cycles"] = json!(tally.planning_cycles);
        summary["planning_fallbacks"] = fallbacks;
        summary["first_planning_fallback"] = json!(first_fallback);
        // Exploration that ends: when the stop rule fired, when the last window ended, and how
        // long μ then took to bring V back under max(V(x(0)), 1 % of its peak) for good.
        let last_window_end = records
            .iter()
            .rposition(|r| r.mode == kle3_core::explore::Mode::Exploring)
            .map(|i| records[i].t + self.explore.dt);
        let v_settle = records.first().map_or(f64::NAN, |r| r.v).max(0.01 * max_v);
        let settled_from = records
            .iter()
            .rposition(|r| r.v.is_nan() || r.v > v_settle)
            .map_or(records.first().map(|r| r.t), |i| {
                records.get(i + 1).map(|r| r.t)
            });
        summary["exploration_stopped_at"] = finite(tr.controller.stopped_at().unwrap_or(f64::NAN));
        summary["last_window_end"] = finite(last_window_end.unwrap_or(f64::NAN));
        summary["v_settle_threshold"] = finite(v_settle);
        summary["settle_time_after_last_window"] = match (last_window_end, settled_from) {
            (Some(end), Some(from)) => json!((from - end).max(0.0)),
            _ => serde_json::Value::Null,
        };
        if let Some(g) = &tr.learner {
            let d: serde_json::Map<String, serde_json::Value> = g
                .diagnostics()
                .into_iter()
                .map(|(k, v)| (k.to_string(), json!(v)))
                .collect();
            summary["learner_diagnostics"] = serde_json::Value::Object(d);
        }
        let [mig1, mig2, lam1, lam2] = halves(&records);
        if matches!(kind, RunKind::Explore) {
            summary["mig_first_half"] = finite(mig1);
            summary["mig_second_half"] = finite(mig2);
            summary["lambda_first_half"] = finite(lam1);
            summary["lambda_second_half"] = finite(lam2);
        }
        summary["mean_perturbation_all"] =
            finite(mean_perturbation.iter().sum::<f64>() / mean_perturbation.len().max(1) as f64);
        // For a pose state on SE(3) (states named g33, pz: the quadrotor): the largest tilt of
        // the body z axis from the world's [deg] (cos tilt = g33) and the largest |pz − pz(0)|.
        if let (Some(g33), Some(pz)) = (
            names.iter().position(|n| n == "g33"),
            names.iter().position(|n| n == "pz"),
        ) {
            let tilt = tally.min_x[g33].clamp(-1.0, 1.0).acos().to_degrees();
            let p0 = tr.x0[pz];
            let dh = (tally.min_x[pz] - p0)
                .abs()
                .max((tally.max_x[pz] - p0).abs());
            summary["worst_tilt_deg"] = finite(tilt);
            summary["worst_height_error"] = finite(dh);
        }
        let shape = shape_curve.map(|curve| {
            let pts = stored
                .as_ref()
                .map(|(zs, ys)| zs.iter().zip(ys).map(|(z, y)| (z[0], y[0])).collect())
                .unwrap_or_default();
            (curve, pts)
        });
        Ok(RunResult {
            mean_perturbation,
            records,
            dataset_csv: String::from_utf8(dataset_csv).unwrap_or_default(),
            learned_model,
            summary,
            shape,
            model_error: Vec::new(),
            curves: Default::default(),
            target_1d: None,
        })
    }
}

/// Per-run numbers of the learning experiments that the aggregate summarises (when present).
const LEARNING_KEYS: [&str; 13] = [
    "final_v",
    "settle_time_after_last_window",
    "model_error_initial",
    "model_error_final",
    "min_stored_delta",
    "mig_first_half",
    "mig_second_half",
    "lambda_first_half",
    "lambda_second_half",
    "learner_replaced",
    "mean_perturbation_all",
    "worst_tilt_deg",
    "worst_height_error",
];

/// Mean of MIG(τ) and of λ over the planning cycles of the first and of the second half of the
/// run: [mig₁, mig₂, λ₁, λ₂] (NaN for a half without planning).
fn halves(records: &[StepRecord]) -> [f64; 4] {
    let mid = records.len() / 2;
    let mean = |rs: &[StepRecord], f: &dyn Fn(&StepRecord) -> f64| {
        let v: Vec<f64> = rs
            .iter()
            .filter(|r| r.planned && r.mig.is_finite())
            .map(f)
            .collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let (a, b) = records.split_at(mid);
    [
        mean(a, &|r| r.mig),
        mean(b, &|r| r.mig),
        mean(a, &|r| r.lambda),
        mean(b, &|r| r.lambda),
    ]
}

/// `x` with `digits` significant digits (scientific outside [1e-3, 1e5)).
fn sig(x: f64, digits: usize) -> String {
    let a = x.abs();
    if a == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{:.*e}", digits.saturating_sub(1), x);
    }
    let decimals = (digits as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// JSON of a finite number, else null.
fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() {
        json!(v)
    } else {
        serde_json::Value::Null
    }
}

impl Report {
    /// Every run of every trial as (label, run): `kl_e3` first, then the baselines.
    fn runs(&self) -> impl Iterator<Item = (&str, &RunResult)> {
        self.trials.iter().flat_map(|t| {
            std::iter::once(("kl_e3", &t.kl_e3))
                .chain(t.baselines.iter().map(|(l, r)| (l.as_str(), r)))
        })
    }

    /// "k of n runs stopped by Ctrl-C (…)" when any run was interrupted.
    pub fn interrupted_runs(&self) -> Option<String> {
        let all: Vec<(&str, &RunResult)> = self.runs().collect();
        let cut: Vec<String> = all
            .iter()
            .filter(|(_, r)| r.summary["interrupted"] == true)
            .map(|(l, r)| {
                format!(
                    "{l} trial {} after {}/{} steps",
                    r.summary["trial"],
                    r.records.len(),
                    r.summary["steps"]
                )
            })
            .collect();
        (!cut.is_empty()).then(|| {
            format!(
                "{} of {} runs stopped by Ctrl-C ({})",
                cut.len(),
                all.len(),
                cut.join("; ")
            )
        })
    }

    /// One line per run whose summary counts a failure the run went on past: a learner that
    /// failed on observations (`learner_errors`), planning cycles that fell back to μ on an
    /// invalid value (`planning_fallbacks`). Empty for a healthy run.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (label, run) in self.runs() {
            let s = &run.summary;
            let k = &s["trial"];
            if let Some(n) = s["learner_errors"].as_u64().filter(|n| *n > 0) {
                out.push(format!(
                    "trial {k}, {label}: the learner failed on {n} observation(s) (they were not stored); the first: {} (summary.json: learner_errors)",
                    s["learner_first_error"].as_str().unwrap_or("")
                ));
            }
            let f = &s["planning_fallbacks"];
            let count = |key: &str| f[key].as_u64().unwrap_or(0);
            let reasons = [
                count("invalid_importance"),
                count("non_finite_objective"),
                count("non_finite_adjoint"),
            ];
            let n: u64 = reasons.iter().sum();
            if n > 0 {
                out.push(format!(
                    "trial {k}: {n} of {} planning cycles fell back to μ (invalid importance {}, non-finite objective {}, non-finite adjoint {}); the first at t = {} s: {} (summary.json: planning_fallbacks)",
                    s["planning_cycles"],
                    reasons[0],
                    reasons[1],
                    reasons[2],
                    s["first_planning_fallback"]["t"],
                    s["first_planning_fallback"]["why"].as_str().unwrap_or("")
                ));
            }
        }
        out
    }

    /// The labels in order (`kl_e3`, then each baseline).
    pub fn labels(&self) -> Vec<String> {
        let mut v = vec!["kl_e3".to_string()];
        if let Some(t) = self.trials.first() {
            v.extend(t.baselines.iter().map(|(l, _)| l.clone()));
        }
        v
    }
    /// Across trials, per label: mean / min / max of coverage, RMSE and mean effort (mean |u|
    /// over controls), and whether the bound and the state limits held in every trial.
    pub fn aggregate(&self) -> serde_json::Value {
        let stat = |v: &[f64]| -> serde_json::Value {
            if v.is_empty() {
                return serde_json::Value::Null;
            }
            let (_, mean, ci95) = super::curves::mean_ci(v.iter().copied());
            json!({
                "mean": mean,
                "ci95": if ci95.is_finite() { json!(ci95) } else { serde_json::Value::Null },
                "min": v.iter().copied().fold(f64::INFINITY, f64::min),
                "max": v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            })
        };
        let mut out = serde_json::Map::new();
        for label in self.labels() {
            let runs: Vec<&RunResult> = self
                .runs()
                .filter(|(l, _)| *l == label)
                .map(|(_, r)| r)
                .collect();
            let nums = |key: &str| -> Vec<f64> {
                runs.iter()
                    .filter_map(|r| r.summary[key].as_f64())
                    .collect()
            };
            let effort: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.summary["mean_effort"].as_array())
                .map(|a| a.iter().filter_map(|v| v.as_f64()).sum::<f64>() / a.len().max(1) as f64)
                .collect();
            let all = |key: &str| -> serde_json::Value {
                let v: Vec<bool> = runs
                    .iter()
                    .filter_map(|r| r.summary[key].as_bool())
                    .collect();
                if v.is_empty() {
                    serde_json::Value::Null
                } else {
                    json!(v.iter().all(|b| *b))
                }
            };
            let mut learning = serde_json::Map::new();
            for key in LEARNING_KEYS {
                let v = nums(key);
                if !v.is_empty() {
                    learning.insert(key.to_string(), stat(&v));
                }
            }
            let curves: Vec<&super::curves::Curves> = runs.iter().map(|r| &r.curves).collect();
            out.insert(
                label,
                json!({
                    "learning": learning,
                    "curves": super::curves::aggregate(&curves),
                    "trials": runs.len(),
                    "kl_divergence": stat(&nums("kl_divergence")),
                    "ergodic_metric": stat(&nums("ergodic_metric")),
                    "visited_fraction": stat(&nums("visited_fraction")),
                    "time_outside_domain": stat(&nums("time_outside_domain")),
                    "rmse": stat(&nums("rmse")),
                    "mean_effort": stat(&effort),
                    "windows": stat(&nums("windows")),
                    "bound_held_with_model_counterfactual": all("bound_held_with_model_counterfactual"),
                    "bound_held_on_world": all("bound_held_on_world"),
                    "state_limits_held": all("state_limits_held"),
                }),
            );
        }
        serde_json::Value::Object(out)
    }

    /// A few lines for a terminal: per label, the coverage metrics, RMSE and effort (means over
    /// trials), and whether the bound and the limits held.
    pub fn table(&self) -> String {
        let agg = self.aggregate();
        let mut s = String::new();
        if let Some(n) = self.interrupted_runs() {
            s += &format!("  INTERRUPTED: {n}\n");
        }
        s += &format!(
            "  {:<16} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>8}  {}\n",
            "run",
            "KL(p‖q)",
            "ergodic",
            "visited",
            "outside",
            "RMSE",
            "effort",
            "windows",
            "βλ held (model V_μ / world V_μ), state limits held"
        );
        let f = |v: &serde_json::Value, digits: usize| {
            v["mean"]
                .as_f64()
                .map_or("—".into(), |x| format!("{x:.digits$}"))
        };
        for label in self.labels() {
            let a = &agg[&label];
            s += &format!(
                "  {:<16} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>8}  {} / {}, {}\n",
                label,
                f(&a["kl_divergence"], 3),
                f(&a["ergodic_metric"], 4),
                f(&a["visited_fraction"], 3),
                f(&a["time_outside_domain"], 3),
                f(&a["rmse"], 4),
                f(&a["mean_effort"], 4),
                a["windows"]["mean"]
                    .as_f64()
                    .map_or("—".into(), |x| format!("{x:.1}")),
                a["bound_held_with_model_counterfactual"]
                    .as_bool()
                    .map_or("—", |b| if b { "yes" } else { "no" }),
                a["bound_held_on_world"]
                    .as_bool()
                    .map_or("—", |b| if b { "yes" } else { "no" }),
                a["state_limits_held"]
                    .as_bool()
                    .map_or("—", |b| if b { "yes" } else { "no" }),
            );
        }
        // The learning experiments: model error, smallest importance, the MIG/λ trend.
        let pm = |v: &serde_json::Value| -> String {
            match (v["mean"].as_f64(), v["ci95"].as_f64()) {
                (Some(m), Some(h)) => format!("{} ± {}", sig(m, 4), sig(h, 2)),
                (Some(m), None) => sig(m, 4),
                _ => "—".into(),
            }
        };
        if self
            .labels()
            .iter()
            .any(|l| agg[l]["learning"]["min_stored_delta"].is_object())
        {
            s += &format!(
                "  {:<16} {:>22} {:>22} {:>28} {:>26}\n",
                "run (mean ± 95%)",
                "model error t=0 → end",
                "min δ of the data set",
                "MIG(τ) 1st → 2nd half",
                "λ [s] 1st → 2nd half"
            );
            for label in self.labels() {
                let a = &agg[&label]["learning"];
                let pair = |k1: &str, k2: &str| {
                    if a[k1].is_object() {
                        format!("{} → {}", pm(&a[k1]), pm(&a[k2]))
                    } else {
                        "—".into()
                    }
                };
                s += &format!(
                    "  {:<16} {:>22} {:>22} {:>28} {:>26}\n",
                    label,
                    pair("model_error_initial", "model_error_final"),
                    pm(&a["min_stored_delta"]),
                    pair("mig_first_half", "mig_second_half"),
                    pair("lambda_first_half", "lambda_second_half"),
                );
            }
        }
        s
    }
}
