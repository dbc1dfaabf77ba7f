//! `type = "least_squares"` (model only): ẋ ≈ A x + B u + c fitted to a recorded data set.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use documented::{Documented, DocumentedFields};
use kle3_core::least_squares::{fit_affine, AffineFit, AffinePlant};
use kle3_core::{Matrix, Plant, Vector};
use serde::Deserialize;

use crate::experiment::csv::read_csv;
use crate::experiment::registry::{BuildContext, BuiltPlant, PlantSpec};
use crate::experiment::ConfigError;

/// (model only) ẋ ≈ A x + B u + c by least squares on a CSV data set with a column per state and
/// control (by the world's names) and a `<state>_rate` column per learned rate — the data set
/// `kle3 train` writes. For a mechanical world the positions' rates are q̇ = v exactly. The fit's
/// RMS residual and R² per rate are printed once when the model is built.
#[derive(Debug, Deserialize, Documented, DocumentedFields, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LeastSquaresSpec {
    /// The data set (CSV), relative to the experiment file.
    pub data: String,
    /// The regressors: names of states and controls (default: every state and control). A state
    /// left out (e.g. a free horizontal position) gets a zero column in A.
    pub inputs: Option<Vec<String>>,
    /// Fit only the rows whose named columns lie in these ranges, `{ column = [lower, upper],
    /// … }` (a local model: e.g. leave out the rows where the robot fell). Default: every row.
    #[serde(default)]
    pub within: std::collections::BTreeMap<String, [f64; 2]>,
}

/// A fit, its inputs (state or control index) and the rows it predicts.
type Fitted = (AffineFit, Vec<(bool, usize)>, Vec<usize>);

/// The cache key: the file, the inputs and the row filter.
type Key = (PathBuf, Vec<String>, String);

/// Fits by file and inputs, so that trials and `validate` fit (and report) once per process.
fn cache() -> &'static Mutex<HashMap<Key, Arc<Fitted>>> {
    static C: OnceLock<Mutex<HashMap<Key, Arc<Fitted>>>> = OnceLock::new();
    C.get_or_init(Default::default)
}

#[typetag::deserialize(name = "least_squares")]
impl PlantSpec for LeastSquaresSpec {
    fn build(
        &self,
        ctx: &BuildContext<'_>,
        world: Option<&dyn Plant>,
    ) -> Result<BuiltPlant, ConfigError> {
        let w = crate::experiment::params::model_only(
            ctx,
            world,
            "least_squares",
            "it needs the world's names",
        )?;
        let dims = w.dims().clone();
        let (nx, nu) = (dims.nx, dims.nu);
        let inputs = self.inputs.clone().unwrap_or_else(|| {
            dims.state_names
                .iter()
                .chain(&dims.control_names)
                .cloned()
                .collect()
        });
        // `["rootz", "rootz"]` was fitted (rank-deficient, mean R² 0.88 → 0.08) and refused
        // later as the policy's missing Lyapunov function.
        crate::experiment::params::distinct_names(ctx, "inputs", &inputs)?;
        let path = ctx.file.resolve(&self.data);
        let key = (path.clone(), inputs.clone(), format!("{:?}", self.within));
        let cached = cache()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&key)
            .cloned();
        let fitted = match cached {
            Some(f) => f,
            None => {
                let f = Arc::new(fit(ctx, &path, &inputs, &self.within, w)?);
                report(&path, &f, &dims.state_names);
                cache()
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .insert(key, f.clone());
                f
            }
        };
        let (fit, cols, rows) = &*fitted;
        let (mut a, mut b, mut c) = (
            Matrix::zeros(nx, nx),
            Matrix::zeros(nx, nu),
            Vector::zeros(nx),
        );
        if let Some(nq) = dims.nq {
            for i in 0..nq {
                a[(i, nq + i)] = 1.0;
            }
        }
        for (o, &i) in rows.iter().enumerate() {
            for (k, &(is_state, j)) in cols.iter().enumerate() {
                if is_state {
                    a[(i, j)] = fit.w[(o, k)];
                } else {
                    b[(i, j)] = fit.w[(o, k)];
                }
            }
            c[i] = fit.c[o];
        }
        let plant = AffinePlant::new(a, b, c, dims, w.control_bounds().clone());
        Ok((Box::new(plant), Vector::zeros(nx)))
    }
}

fn fit(
    ctx: &BuildContext<'_>,
    path: &Path,
    inputs: &[String],
    within: &std::collections::BTreeMap<String, [f64; 2]>,
    w: &dyn Plant,
) -> Result<Fitted, ConfigError> {
    let dims = w.dims();
    let (header, mut data) = read_csv(path).map_err(|e| ctx.error(format!("data: {e}")))?;
    let col = |name: &str| header.iter().position(|h| h == name);
    let mut ranges = Vec::new();
    for (name, [lo, hi]) in within {
        let c = col(name).ok_or_else(|| {
            ctx.error(format!(
                "within: {} has no column `{name}` (columns: {})",
                path.display(),
                header.join(", ")
            ))
        })?;
        if lo.partial_cmp(hi) != Some(std::cmp::Ordering::Less) {
            return Err(ctx.error(format!(
                "within: {name} = [{lo}, {hi}]: expected lower < upper"
            )));
        }
        ranges.push((c, *lo, *hi));
    }
    data.retain(|r| ranges.iter().all(|&(c, lo, hi)| (lo..=hi).contains(&r[c])));
    let mut cols = Vec::new();
    let mut zcols = Vec::new();
    for name in inputs {
        let which = if let Some(i) = dims.state_names.iter().position(|s| s == name) {
            (true, i)
        } else if let Some(i) = dims.control_names.iter().position(|s| s == name) {
            (false, i)
        } else {
            return Err(crate::experiment::params::unknown_component(
                ctx, "inputs", name, dims,
            ));
        };
        let c = col(name).ok_or_else(|| {
            ctx.error(format!(
                "data: {} has no column `{name}` (columns: {})",
                path.display(),
                header.join(", ")
            ))
        })?;
        cols.push(which);
        zcols.push(c);
    }
    // The rates to fit: every state's, except a mechanical world's positions (q̇ = v).
    let first = dims.nq.unwrap_or(0);
    let mut rows = Vec::new();
    let mut ycols = Vec::new();
    for i in first..dims.nx {
        let name = format!("{}_rate", dims.state_names[i]);
        let c = col(&name).ok_or_else(|| {
            ctx.error(format!(
                "data: {} has no column `{name}` (the measured rate of `{}`; columns: {})",
                path.display(),
                dims.state_names[i],
                header.join(", ")
            ))
        })?;
        rows.push(i);
        ycols.push(c);
    }
    for (i, r) in data.iter().enumerate() {
        if let Some(&c) = zcols.iter().chain(&ycols).find(|&&c| !r[c].is_finite()) {
            return Err(ctx.error(format!(
                "data: {}: row {} of those used: column `{}` is not a finite number",
                path.display(),
                i + 1,
                header[c]
            )));
        }
    }
    let z: Vec<Vec<f64>> = data
        .iter()
        .map(|r| zcols.iter().map(|&c| r[c]).collect())
        .collect();
    let y: Vec<Vec<f64>> = data
        .iter()
        .map(|r| ycols.iter().map(|&c| r[c]).collect())
        .collect();
    let f = fit_affine(&z, &y).map_err(|e| ctx.error(format!("data: {}: {e}", path.display())))?;
    Ok((f, cols, rows))
}

fn report(path: &Path, f: &Fitted, names: &[String]) {
    let (fit, _, rows) = f;
    let worst = rows
        .iter()
        .enumerate()
        .map(|(o, &i)| (fit.r_squared[o], &names[i], fit.rms_residual[o]))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let mean_r2 = fit.r_squared.iter().filter(|r| r.is_finite()).sum::<f64>()
        / fit
            .r_squared
            .iter()
            .filter(|r| r.is_finite())
            .count()
            .max(1) as f64;
    if let Some((r2, name, rms)) = worst {
        eprintln!(
            "least_squares: {} rates fitted from {} rows of {}: mean R² {mean_r2:.3}; worst `{name}` R² {r2:.3}, RMS residual {rms:.3e}",
            rows.len(),
            fit.rows,
            path.display()
        );
    }
}
