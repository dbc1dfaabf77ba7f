//! Times the linear-independence importance δ(s) of N samples for a GP fitted to M points, on data
//! given as JSON {"x": [[..]..], "y": [[..]..], "samples": [[..]..], "lengthscale": ℓ,
//! "signal_variance": s², "noise_variance": σ²}; prints {"median_us": …, "p90_us": …, "delta": [...]}
//! Used by tools/bench/gp_importance_vs_sklearn.py.

use kle3_core::gp::{Rbf, SparseGp};
use kle3_core::{ImportanceMeasure, LinearIndependence, Vector};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: gp_importance_timing DATA.json")?;
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let rows = |k: &str| -> Result<Vec<Vector>, Box<dyn std::error::Error>> {
        let r: Vec<Vec<f64>> = serde_json::from_value(doc[k].clone())?;
        Ok(r.into_iter().map(Vector::from_vec).collect())
    };
    let (x, y, s) = (rows("x")?, rows("y")?, rows("samples")?);
    let f = |k: &str| doc[k].as_f64().ok_or(format!("{k} missing"));
    let kernel = Rbf::isotropic(x[0].len(), f("lengthscale")?, f("signal_variance")?)?;
    let mut gp = SparseGp::new(kernel, f("noise_variance")?, x.len(), y[0].len())?;
    for (xi, yi) in x.iter().zip(&y) {
        gp.add(xi, yi)?;
    }
    let mut out = vec![0.0; s.len()];
    let mut times = Vec::new();
    for _ in 0..2000 {
        let t = std::time::Instant::now();
        LinearIndependence.evaluate(&gp, &s, &mut out);
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{}",
        serde_json::json!({"median_us": times[times.len() / 2], "p90_us": times[times.len() * 9 / 10], "delta": out})
    );
    Ok(())
}
