//! The learning curves of a run on a common time grid (the paper's quadrotor figure, panels
//! (a)–(d)), and their mean with a 95 % interval across trials.
//!
//! On the grid t_k = k·Δ (Δ = `[evaluation] every`, else 0.5 s), k = 1 … K:
//! - `model_error`: the learner's model error at t_k (`[evaluation]`; NaN without it);
//! - `min_delta`: the data set's smallest importance minᵢ δᵢ at the last step before t_k;
//! - `mig`: the mean MIG(τ) of the planning cycles in (t_{k−1}, t_k] (NaN if none planned);
//! - `lambda`: the mean λ of those cycles (0 for a cycle whose line search found no window);
//! - `kl_divergence`, `ergodic_metric`: the coverage metrics of [`super::metrics`] at t_k.
//!
//! Across trials, per grid point: the mean of the finite values and the 95 % interval of the
//! mean, mean ± t₀.₉₇₅,ₙ₋₁·s/√n (Student's t, s the sample standard deviation).

use serde_json::json;

use super::trial::StepRecord;

/// The curves' names: the paper's four panels, then the coverage metrics of
/// [`super::metrics`] (KL divergence of the trajectory so far from the importance, ergodic
/// metric).
pub const METRICS: [&str; 6] = [
    "model_error",
    "min_delta",
    "mig",
    "lambda",
    "kl_divergence",
    "ergodic_metric",
];

/// One run's curves.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curves {
    /// Grid times t_k \[s\].
    pub t: Vec<f64>,
    /// Per metric of [`METRICS`], one value per grid time.
    pub values: [Vec<f64>; 6],
}

impl Curves {
    /// From a run's records and its `(t, value)` series of the model error, the KL divergence
    /// and the ergodic metric, on the grid of spacing `every`.
    pub fn from_run(
        records: &[StepRecord],
        series: [&[(f64, f64)]; 3],
        every: f64,
        dt: f64,
    ) -> Self {
        let Some(last) = records.last() else {
            return Self::default();
        };
        let end = last.t + dt;
        let k_max = ((end / every) + 1e-9).floor() as usize;
        let mut c = Self::default();
        let mut r = 0;
        for k in 1..=k_max {
            let tk = k as f64 * every;
            let (mut mig, mut lam, mut n) = (0.0, 0.0, 0usize);
            let mut min_delta = f64::NAN;
            while r < records.len() && records[r].t + dt <= tk + 1e-9 {
                let rec = &records[r];
                if rec.planned && rec.mig.is_finite() {
                    mig += rec.mig;
                    lam += rec.lambda;
                    n += 1;
                }
                min_delta = rec.min_delta;
                r += 1;
            }
            let at = |s: &[(f64, f64)]| {
                s.iter()
                    .find(|(t, _)| (t - tk).abs() < 0.5 * dt)
                    .map_or(f64::NAN, |e| e.1)
            };
            let err = at(series[0]);
            let (mig, lam) = if n > 0 {
                (mig / n as f64, lam / n as f64)
            } else {
                (f64::NAN, f64::NAN)
            };
            c.t.push(tk);
            for (i, v) in [err, min_delta, mig, lam, at(series[1]), at(series[2])]
                .into_iter()
                .enumerate()
            {
                c.values[i].push(v);
            }
        }
        c
    }
}

/// Two-sided 95 % quantile of Student's t with `df` degrees of freedom (exact to 3 decimals
/// for df ≤ 5 from the table, a Cornish–Fisher series beyond: 2.045 at df = 29 vs 2.0452).
pub fn t975(df: usize) -> f64 {
    const TABLE: [f64; 5] = [12.706, 4.303, 3.182, 2.776, 2.571];
    if df == 0 {
        return f64::NAN;
    }
    if df <= 5 {
        return TABLE[df - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let v = df as f64;
    z + (z.powi(3) + z) / (4.0 * v)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * v.powi(3))
}

/// (n, mean, 95 % half-width of the mean) of the finite values.
pub fn mean_ci(values: impl IntoIterator<Item = f64>) -> (usize, f64, f64) {
    let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (0, f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (1, mean, f64::NAN);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (n, mean, t975(n - 1) * (var / n as f64).sqrt())
}

/// Mean and 95 % interval per grid time of several runs' curves (the shortest grid).
pub fn aggregate(runs: &[&Curves]) -> serde_json::Value {
    let k = runs.iter().map(|c| c.t.len()).min().unwrap_or(0);
    let t: Vec<f64> = runs.first().map_or(Vec::new(), |c| c.t[..k].to_vec());
    let mut out = serde_json::Map::new();
    out.insert("t".into(), json!(t));
    for (m, name) in METRICS.iter().enumerate() {
        let (mut mean, mut lo, mut hi, mut n) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for j in 0..k {
            let (nj, mj, h) = mean_ci(runs.iter().map(|c| c.values[m][j]));
            n.push(nj);
            mean.push(mj);
            lo.push(mj - h);
            hi.push(mj + h);
        }
        out.insert(
            name.to_string(),
            json!({ "n": n, "mean": mean, "ci95_low": lo, "ci95_high": hi }),
        );
    }
    serde_json::Value::Object(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_published_table() {
        // Student's t, 0.975 quantile (e.g. Abramowitz & Stegun, table 26.10).
        for (df, t) in [
            (1, 12.706),
            (5, 2.571),
            (6, 2.447),
            (10, 2.228),
            (29, 2.045),
            (120, 1.980),
        ] {
            assert!((t975(df) - t).abs() < 2e-3, "df {df}: {} vs {t}", t975(df));
        }
    }

    #[test]
    fn the_interval_of_a_known_sample() {
        // 1, 2, 3, 4: mean 2.5, s = 1.2910, t(3) = 3.182 → half-width 2.054.
        let (n, m, h) = mean_ci([1.0, 2.0, 3.0, 4.0, f64::NAN]);
        assert_eq!(n, 4);
        assert!(
            (m - 2.5).abs() < 1e-12 && (h - 2.0542).abs() < 1e-3,
            "{m} {h}"
        );
    }
}
