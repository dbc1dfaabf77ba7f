//! exp(x) without a libm call, for the coverage objective's inner loops (millions of Gaussian
//! kernel values per second): Cody–Waite reduction x = k·ln2 + r, |r| ≤ ln2/2, a degree-13 Taylor
//! polynomial for e^r (truncation < 4e-18), and 2^k assembled from exponent bits. Branch-free
//! (selects only), so loops over it vectorise.
//! Accuracy: within 2 ulp (4.5e-16 relative) of `f64::exp` for x ∈ [−708, 709] (tested);
//! results below 2⁻¹⁰²² (x < −708) are flushed to 0, x > 709 saturates at e^709. Kernel sums only
//! ever take e^{x − max} ≤ 1, where terms below 1e-307 cannot change the sum.

const LOG2E: f64 = std::f64::consts::LOG2_E;
/// ln 2 split so that k·LN2_HI is exact for |k| < 2¹¹ (fdlibm's constants).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5·2⁵²: adding and subtracting it rounds to the nearest integer.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// e^x (see the module docs for range and accuracy).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let xc = x.clamp(-708.0, 709.0);
    let t = xc * LOG2E + ROUND;
    let k = t - ROUND;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // Σ_{n≤13} rⁿ/n! by Estrin's scheme: pairs, then powers r², r⁴, r⁸ — a dependency chain
    // of depth 4 instead of Horner's 13, so the vectorised loop keeps several vectors in flight
    // (measured on 2000 kernel values: 3.5 µs → 2.2 µs with AVX-512) at the same accuracy.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = 1.0 + r;
    let p23 = 0.5 + r * (1.0 / 6.0);
    let p45 = 1.0 / 24.0 + r * (1.0 / 120.0);
    let p67 = 1.0 / 720.0 + r * (1.0 / 5_040.0);
    let p89 = 1.0 / 40_320.0 + r * (1.0 / 362_880.0);
    let p1011 = 1.0 / 3_628_800.0 + r * (1.0 / 39_916_800.0);
    let p1213 = 1.0 / 479_001_600.0 + r * (1.0 / 6_227_020_800.0);
    let q0 = p01 + r2 * p23;
    let q1 = p45 + r2 * p67;
    let q2 = p89 + r2 * p1011;
    let s0 = q0 + r4 * q1;
    let s1 = q2 + r4 * p1213;
    let p = s0 + r8 * s1;
    // t's low mantissa bits hold k (t = 1.5·2⁵² + k), so 2^k needs integer adds and shifts only.
    let kb = t.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f64::from_bits(kb.wrapping_add(1023) << 52);
    if x < -708.0 {
        0.0
    } else {
        p * scale
    }
}

/// Σᵢ e^{xᵢ − shift} over a slice, writing each term into `out` (same length).
/// Compiled for several instruction sets (AVX-512, AVX2 + FMA, baseline) and dispatched at run
/// time, so the loop uses the widest vectors the CPU has.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub fn exp_sum_into(xs: &[f64], shift: f64, out: &mut [f64]) -> f64 {
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = exp(x - shift);
    }
    sum(out)
}

/// `out[i] = scale · e^{out[i]}` in place (dispatched like [`exp_sum_into`]).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub fn scaled_exp_in_place(out: &mut [f64], scale: f64) {
    for o in out.iter_mut() {
        *o = scale * exp(*o);
    }
}

/// Σᵢ e^{xᵢ − shift} over a slice (see [`exp_sum_into`]), through a stack buffer.
#[inline]
pub fn exp_sum(xs: &[f64], shift: f64) -> f64 {
    let mut buf = [0.0f64; 64];
    let mut s = 0.0;
    for c in xs.chunks(64) {
        let b = &mut buf[..c.len()];
        s += exp_sum_into(c, shift, b);
    }
    s
}

/// Σᵢ aᵢbᵢ with four accumulators.
#[inline]
pub fn sum_products(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Σᵢ xᵢ with four accumulators.
#[inline]
pub fn sum(xs: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for i in 0..4 {
            acc[i] += c[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for &x in rest {
        s += x;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::exp;

    #[test]
    fn fast_exp_matches_libm_to_two_ulp() {
        let mut worst: f64 = 0.0;
        let mut s = 1u64;
        for i in 0..200_000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = if i % 2 == 0 {
                -708.0 + 1417.0 * u
            } else {
                -40.0 * u
            };
            let (a, b) = (exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 4.5e-16, "worst relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-709.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(1000.0).is_finite());
        let xs: Vec<f64> = (0..37).map(|i| -0.7 * i as f64).collect();
        let exact: f64 = xs.iter().map(|x| (x - 0.3f64).exp()).sum();
        assert!((super::exp_sum(&xs, 0.3) - exact).abs() < 1e-15 * exact);
        let mut out = vec![0.0; 37];
        assert!((super::exp_sum_into(&xs, 0.3, &mut out) - exact).abs() < 1e-15 * exact);
        assert!((out[5] - (-3.8f64).exp()).abs() < 1e-16);
    }
}
