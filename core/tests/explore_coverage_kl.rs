//! The coverage objective against a direct evaluation of its definition (docs/design.md, cycle steps 3–4):
//! ln Q_j = ln Σ_k exp(−½ (s_j − v_k)ᵀ Σ⁻¹ (s_j − v_k)) over remembered and predicted points,
//! q = Q / Σ Q, D = Σ_j p_j ln(p_j / q_j); the incremental `kl_from` against a full `kl`, and
//! the exact gradient against central differences — with diagonal and full Σ, with and without
//! memory, and with samples so far from every point that each exp underflows to 0 in f64.

use kle3_core::explore::{Coverage, SearchDomain};
use kle3_core::{Dims, Matrix, Vector};

/// A small LCG in [−1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn vector(&mut self, d: usize, scale: f64) -> Vector {
        Vector::from_fn(d, |_, _| scale * self.next())
    }
}

fn domain(d: usize, half_width: f64) -> SearchDomain {
    let names: Vec<String> = (0..d).map(|i| format!("x{i}")).collect();
    let dims = Dims::named(names.clone(), vec!["u".to_string()]);
    let spec: Vec<(&str, f64, f64)> = names
        .iter()
        .map(|n| (n.as_str(), -half_width, half_width))
        .collect();
    SearchDomain::new(&dims, &spec).unwrap()
}

fn sigma(d: usize, full: bool, scale: f64) -> Matrix {
    if !full {
        return Matrix::from_fn(d, d, |i, j| {
            if i == j {
                scale * (1.0 + 0.3 * i as f64)
            } else {
                0.0
            }
        });
    }
    let a = Matrix::from_fn(d, d, |i, j| ((i * 3 + j * 5) as f64 * 0.7).sin());
    (&a * a.transpose() + Matrix::identity(d, d)) * scale
}

/// D_KL straight from the definition, with a max-shifted log-sum-exp per sample.
fn direct_kl(cov: &Coverage, sigma: &Matrix, memory: &[Vector], v: &[Vector]) -> f64 {
    let s_inv = sigma.clone().try_inverse().unwrap();
    let ln_q: Vec<f64> = cov
        .samples()
        .iter()
        .map(|s| {
            let e: Vec<f64> = memory
                .iter()
                .chain(v)
                .map(|x| {
                    let d = s - x;
                    -0.5 * (d.transpose() * &s_inv * &d)[(0, 0)]
                })
                .collect();
            let m = e.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            m + e.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
        })
        .collect();
    let m = ln_q.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ln_s = m + ln_q.iter().map(|x| (x - m).exp()).sum::<f64>().ln();
    cov.p()
        .iter()
        .zip(&ln_q)
        .map(|(p, lq)| p * (p.ln() - (lq - ln_s)))
        .sum()
}

struct Case {
    d: usize,
    full: bool,
    /// Σ scale (small: far samples underflow).
    sigma: f64,
    memory: usize,
    points: usize,
}

fn setup(c: &Case, seed: u64) -> (Coverage, Matrix, Vec<Vector>, Vec<Vector>) {
    let dom = domain(c.d, 1.0);
    let sig = sigma(c.d, c.full, c.sigma);
    let mut cov = Coverage::new(&dom, &sig, 30, c.memory.max(1), c.points, seed, 1e-3).unwrap();
    let mut rng = Lcg(seed);
    let p_tilde: Vec<f64> = (0..30).map(|_| 1.0 + rng.next()).collect();
    cov.set_importance(&p_tilde).unwrap();
    // Points in a corner of the domain, so that some samples are far from all of them.
    let memory: Vec<Vector> = (0..c.memory)
        .map(|_| rng.vector(c.d, 0.2).add_scalar(-0.6))
        .collect();
    for m in &memory {
        cov.remember(m);
    }
    cov.prepare();
    let v: Vec<Vector> = (0..c.points)
        .map(|_| rng.vector(c.d, 0.2).add_scalar(-0.5))
        .collect();
    (cov, sig, memory, v)
}

const CASES: [Case; 6] = [
    Case {
        d: 1,
        full: false,
        sigma: 0.01,
        memory: 40,
        points: 25,
    },
    Case {
        d: 1,
        full: false,
        sigma: 0.01,
        memory: 0,
        points: 25,
    },
    Case {
        d: 3,
        full: true,
        sigma: 0.05,
        memory: 12,
        points: 9,
    },
    Case {
        d: 5,
        full: false,
        sigma: 0.2,
        memory: 7,
        points: 16,
    },
    // Σ so small that most samples' kernels underflow to exactly 0 (whitened distances ≫ 38).
    Case {
        d: 2,
        full: false,
        sigma: 1e-4,
        memory: 10,
        points: 12,
    },
    Case {
        d: 2,
        full: true,
        sigma: 2e-5,
        memory: 0,
        points: 12,
    },
];

#[test]
fn coverage_kl_equals_the_direct_definition_even_where_every_kernel_underflows() {
    for (i, c) in CASES.iter().enumerate() {
        let (mut cov, sig, memory, v) = setup(c, 11 + i as u64);
        let kl = cov.kl(&v);
        let direct = direct_kl(&cov, &sig, &memory, &v);
        assert!(kl.is_finite(), "case {i}: KL {kl}");
        assert!(
            (kl - direct).abs() <= 1e-10 * direct.abs().max(1.0),
            "case {i}: KL {kl} vs direct {direct}"
        );
        let qsum: f64 = cov.q().iter().sum();
        assert!((qsum - 1.0).abs() < 1e-12, "case {i}: Σq = {qsum}");
    }
}

#[test]
fn kl_from_equals_a_full_evaluation_of_the_changed_points() {
    for (i, c) in CASES.iter().enumerate() {
        let (mut cov, sig, memory, v) = setup(c, 21 + i as u64);
        let mut rng = Lcg(99 + i as u64);
        for from in [0, 1, c.points / 2, c.points - 1, c.points] {
            cov.kl(&v);
            let mut w = v.clone();
            for x in &mut w[from..] {
                *x += rng.vector(c.d, 0.05);
            }
            let partial = cov.kl_from(&w, from, from);
            let direct = direct_kl(&cov, &sig, &memory, &w);
            assert!(
                (partial - direct).abs() <= 1e-10 * direct.abs().max(1.0),
                "case {i}, from {from}: kl_from {partial} vs direct {direct}"
            );
        }
    }
}

#[test]
fn a_memory_weight_of_one_half_equals_every_predicted_point_counted_twice() {
    for (i, c) in CASES.iter().enumerate() {
        if c.memory == 0 {
            continue;
        }
        let (mut cov, sig, memory, v) = setup(c, 51 + i as u64);
        // Weight 1, every predicted point twice (a coverage sized for them).
        let twice: Vec<Vector> = v.iter().flat_map(|x| [x.clone(), x.clone()]).collect();
        let dom = domain(c.d, 1.0);
        let mut cov2 =
            Coverage::new(&dom, &sig, 30, c.memory, 2 * c.points, 51 + i as u64, 1e-3).unwrap();
        let mut rng = Lcg(51 + i as u64);
        let p_tilde: Vec<f64> = (0..30).map(|_| 1.0 + rng.next()).collect();
        cov2.set_importance(&p_tilde).unwrap();
        for m in &memory {
            cov2.remember(m);
        }
        cov2.prepare();
        let reference = cov2.kl(&twice);
        cov.set_memory_weight(0.5);
        cov.prepare();
        let weighted = cov.kl(&v);
        assert!(
            (weighted - reference).abs() <= 1e-12 * reference.abs().max(1.0),
            "case {i}: weighted memory {weighted} vs doubled points {reference}"
        );
    }
}

#[test]
fn kl_from_keeping_unchanged_rows_equals_recomputing_them_bit_for_bit() {
    for (i, c) in CASES.iter().enumerate() {
        if c.points < 4 {
            continue;
        }
        let (mut cov, _, _, v) = setup(c, 41 + i as u64);
        let mut rng = Lcg(7 + i as u64);
        let from = c.points / 4;
        cov.kl(&v);
        // Successive partial evaluations from the same `from`, each changing a shorter tail.
        let mut w = v.clone();
        for x in &mut w[from..] {
            *x += rng.vector(c.d, 0.05);
        }
        cov.kl_from(&w, from, from);
        for keep_to in [from + 1, (from + c.points) / 2, c.points - 1, c.points] {
            for x in &mut w[keep_to..] {
                *x += rng.vector(c.d, 0.05);
            }
            let kept = cov.kl_from(&w, from, keep_to);
            let fresh = cov.kl_from(&w, from, from);
            assert_eq!(
                kept.to_bits(),
                fresh.to_bits(),
                "case {i}, rows kept to {keep_to}"
            );
        }
        // After a full evaluation nothing is kept, whatever the caller says.
        cov.kl(&v);
        let after = cov.kl_from(&w, from, c.points);
        cov.kl(&v);
        assert_eq!(
            after.to_bits(),
            cov.kl_from(&w, from, from).to_bits(),
            "case {i}"
        );
    }
}

#[test]
fn coverage_gradient_matches_central_differences() {
    for (i, c) in CASES.iter().enumerate() {
        let (mut cov, _, _, v) = setup(c, 31 + i as u64);
        cov.kl(&v);
        let mut grad = vec![Vector::zeros(c.d); c.points];
        cov.gradient(&v, &mut grad);
        let h = 1e-6 * c.sigma.sqrt();
        let mut worst: f64 = 0.0;
        let scale = grad.iter().map(|g| g.amax()).fold(0.0, f64::max);
        for k in 0..c.points {
            for a in 0..c.d {
                let (mut plus, mut minus) = (v.clone(), v.clone());
                plus[k][a] += h;
                minus[k][a] -= h;
                let fd = (cov.kl(&plus) - cov.kl(&minus)) / (2.0 * h);
                worst = worst.max((fd - grad[k][a]).abs());
            }
        }
        assert!(
            worst <= 1e-5 * scale.max(1e-12),
            "case {i}: worst |fd − grad| {worst:e}, largest |grad| {scale:e}"
        );
    }
}

#[test]
fn kl_from_leaves_the_cache_that_the_gradient_reads_untouched() {
    // kl_from evaluates other points; the gradient still belongs to the last full kl.
    for (i, c) in CASES.iter().enumerate() {
        let (mut cov, _, _, v) = setup(c, 41 + i as u64);
        cov.kl(&v);
        let mut before = vec![Vector::zeros(c.d); c.points];
        cov.gradient(&v, &mut before);
        let w: Vec<Vector> = v.iter().map(|x| x.add_scalar(0.1)).collect();
        cov.kl_from(&w, 1.min(c.points), 1.min(c.points));
        let mut after = vec![Vector::zeros(c.d); c.points];
        cov.gradient(&v, &mut after);
        assert_eq!(before, after, "case {i}");
    }
}
