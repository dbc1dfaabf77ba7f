//! kle3's CARE/DARE against scipy and python-control on 32 random stabilisable systems
//! (fixtures from `tools/oracles/lqr_oracle.py`): K and P to 1e-8 relative (Frobenius).

use kle3_core::{solve_care, solve_dare, Matrix};
use serde_json::Value;

fn matrix(v: &Value) -> Matrix {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).expect("matrix");
    let (r, c) = (rows.len(), rows.first().map_or(0, Vec::len));
    Matrix::from_fn(r, c, |i, j| rows[i][j])
}

fn rel(a: &Matrix, b: &Matrix) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn riccati_solutions_match_scipy_and_python_control() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/lqr_oracle.json"
    ))
    .expect("fixture present (regenerate with tools/oracles/lqr_oracle.py)");
    let doc: Value = serde_json::from_str(&text).expect("valid JSON");
    let cases = doc["cases"].as_array().expect("cases");
    assert_eq!(
        cases.len(),
        32,
        "4 sizes × 4 input counts × continuous/discrete"
    );
    let mut worst: f64 = 0.0;
    for case in cases {
        let (a, b, q, r) = (
            matrix(&case["a"]),
            matrix(&case["b"]),
            matrix(&case["q"]),
            matrix(&case["r"]),
        );
        let (p_ref, k_ref) = (matrix(&case["p"]), matrix(&case["k"]));
        let kind = case["kind"].as_str().unwrap();
        let sol = match kind {
            "continuous" => solve_care(&a, &b, &q, &r),
            _ => solve_dare(&a, &b, &q, &r),
        }
        .unwrap_or_else(|e| panic!("{kind} n={} m={}: {e}", case["n"], case["m"]));
        let (ek, ep) = (rel(&sol.k, &k_ref), rel(&sol.p, &p_ref));
        worst = worst.max(ek).max(ep);
        assert!(
            ek < 1e-8 && ep < 1e-8,
            "{kind} n={} m={}: rel err K {ek:.2e}, P {ep:.2e} (iterations {}, residual {:.2e})",
            case["n"],
            case["m"],
            sol.iterations,
            sol.residual
        );
    }
    eprintln!("worst relative error against the oracle: {worst:.2e}");
}
