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
    exp_with::<false>(x)
}

/// a·b + c, fused (one rounding) when `FUSED` — only inside the dispatched loops, whose
/// instruction sets have FMA; elsewhere a fused multiply-add would be a libm call.
#[inline(always)]
fn mul_add<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// [`exp`], with fused multiply-adds when `FUSED` (same accuracy bound, half the operations).
#[inline(always)]
fn exp_with<const FUSED: bool>(x: f64) -> f64 {
    let fma = mul_add::<FUSED>;
    let xc = x.clamp(-708.0, 709.0);
    let t = fma(xc, LOG2E, ROUND);
    let k = t - ROUND;
    let r = fma(-k, LN2_LO, fma(-k, LN2_HI, xc));
    // Σ_{n≤13} rⁿ/n! by Estrin's scheme: pairs, then powers r², r⁴, r⁸ — a dependency chain
    // of depth 4 instead of Horner's 13, so the vectorised loop keeps several vectors in flight
    // (measured on 2000 kernel values: 3.5 µs → 2.2 µs with AVX-512) at the same accuracy.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = 1.0 + r;
    let p23 = fma(r, 1.0 / 6.0, 0.5);
    let p45 = fma(r, 1.0 / 120.0, 1.0 / 24.0);
    let p67 = fma(r, 1.0 / 5_040.0, 1.0 / 720.0);
    let p89 = fma(r, 1.0 / 362_880.0, 1.0 / 40_320.0);
    let p1011 = fma(r, 1.0 / 39_916_800.0, 1.0 / 3_628_800.0);
    let p1213 = fma(r, 1.0 / 6_227_020_800.0, 1.0 / 479_001_600.0);
    let q0 = fma(r2, p23, p01);
    let q1 = fma(r2, p67, p45);
    let q2 = fma(r2, p1011, p89);
    let s0 = fma(r4, q1, q0);
    let s1 = fma(r4, p1213, q2);
    let p = fma(r8, s1, s0);
    // t's low mantissa bits hold k (t = 1.5·2⁵² + k), so 2^k needs integer adds and shifts only.
    let kb = t.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f64::from_bits(kb.wrapping_add(1023) << 52);
    if x < -708.0 {
        0.0
    } else {
        p * scale
    }
}

/// Whether the dispatched clone being compiled has FMA (a constant per clone).
macro_rules! fused {
    () => {
        multiversion::target::target_cfg_f!(any(target_feature = "fma", target_feature = "avx512f"))
    };
}

/// Σᵢ e^{xᵢ − shift} over a slice, writing each term into `out` (same length).
/// Compiled for several instruction sets (AVX-512, AVX2 + FMA, baseline) and dispatched at run
/// time, so the loop uses the widest vectors the CPU has.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub fn exp_sum_into(xs: &[f64], shift: f64, out: &mut [f64]) -> f64 {
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = exp_with::<{ fused!() }>(x - shift);
    }
    sum(out)
}

/// `xs[i] = e^{xs[i]}` in place (dispatched like [`exp_sum_into`]).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub fn exp_in_place(xs: &mut [f64]) {
    for x in xs.iter_mut() {
        *x = exp_with::<{ fused!() }>(*x);
    }
}

/// `out[i] = scale · e^{out[i]}` in place (dispatched like [`exp_sum_into`]).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
pub fn scaled_exp_in_place(out: &mut [f64], scale: f64) {
    for o in out.iter_mut() {
        *o = scale * exp_with::<{ fused!() }>(*o);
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

/// ln x for positive, normal, finite x (the caller checks; see [`ln_in_place`]): x = 2ᵉ·m with
/// m ∈ [√½, √2), ln m = 2 atanh(s) with s = (m − 1)/(m + 1), |s| ≤ 0.1716, as a series in s²
/// (11 terms, truncation < 1e-18), e·ln2 in two parts. Branch-free, so loops over it vectorise.
/// Within 2 ulp of `f64::ln` (tested).
#[inline(always)]
pub fn ln_positive(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    // Select, not branch: m in [√½, √2).
    let big = m > std::f64::consts::SQRT_2;
    m = if big { 0.5 * m } else { m };
    e += i64::from(big);
    // fdlibm's form: ln(1 + f) = f − f²/2 + s(f²/2 + R), R = 2 Σ_{i≥1} s²ⁱ/(2i+1), so the
    // leading term f = m − 1 is exact and only small corrections are rounded.
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let z2 = z * z;
    let z4 = z2 * z2;
    let z8 = z4 * z4;
    // Σ_{i=1..11} z^{i−1}/(2i+1), Estrin.
    let c = |i: u32| 1.0 / (2 * i + 1) as f64;
    let p01 = c(1) + z * c(2);
    let p23 = c(3) + z * c(4);
    let p45 = c(5) + z * c(6);
    let p67 = c(7) + z * c(8);
    let p89 = c(9) + z * c(10);
    let q0 = p01 + z2 * p23;
    let q1 = p45 + z2 * p67;
    let q2 = p89 + z2 * c(11);
    let tail = (q0 + z4 * q1) + z8 * q2;
    let r = 2.0 * z * tail;
    let hfsq = 0.5 * f * f;
    let ef = e as f64;
    ef * LN2_HI + (f - (hfsq - (s * (hfsq + r) + ef * LN2_LO)))
}

/// `xs[i] = ln xs[i]` in place: vectorised when every entry is positive, normal and finite
/// (dispatched like [`exp_sum_into`]), else `f64::ln` for all (NaN, ±∞, 0 and subnormals keep
/// their exact meaning).
pub fn ln_in_place(xs: &mut [f64]) {
    if xs.iter().all(|x| x.is_normal() && *x > 0.0) {
        ln_positive_in_place(xs);
    } else {
        for x in xs.iter_mut() {
            *x = x.ln();
        }
    }
}

#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq", "x86_64+avx2+fma"))]
fn ln_positive_in_place(xs: &mut [f64]) {
    for x in xs.iter_mut() {
        *x = ln_positive(*x);
    }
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

    /// 200 000 (index, u) with u uniform in [0, 1) from a fixed LCG seeded with `seed`.
    fn uniforms(seed: u64) -> impl Iterator<Item = (usize, f64)> {
        (0..200_000).scan(seed, |s, i| {
            *s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            Some((i, (*s >> 11) as f64 / (1u64 << 53) as f64))
        })
    }

    #[test]
    fn fast_exp_matches_libm_to_two_ulp() {
        let mut worst: f64 = 0.0;
        for (i, u) in uniforms(1) {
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

    #[test]
    fn fast_ln_matches_libm_to_two_ulp() {
        let mut worst: f64 = 0.0;
        let mut xs = Vec::new();
        for (i, u) in uniforms(7) {
            // Log-uniform over 1e-300..1e300, and densely around 1 (cancellation region).
            let x = if i % 2 == 0 {
                10f64.powf(-300.0 + 600.0 * u)
            } else {
                0.5 + u
            };
            let (a, b) = (super::ln_positive(x), x.ln());
            let err = if b == 0.0 {
                a.abs()
            } else {
                ((a - b) / b).abs()
            };
            worst = worst.max(err);
            xs.push(x);
        }
        assert!(worst < 4.5e-16, "worst relative error {worst:e}");
        assert_eq!(super::ln_positive(1.0), 0.0);
        let mut ys = xs.clone();
        super::ln_in_place(&mut ys);
        assert!(xs
            .iter()
            .zip(&ys)
            .all(|(x, y)| (x.ln() - y).abs() <= 4.5e-16 * x.ln().abs().max(1e-300)));
        let mut special = [0.0, -1.0, f64::INFINITY, f64::NAN, 1e-310, 2.0];
        super::ln_in_place(&mut special);
        assert_eq!(special[0], f64::NEG_INFINITY);
        assert!(special[1].is_nan() && special[3].is_nan());
        assert_eq!(special[2], f64::INFINITY);
        assert_eq!(special[4], 1e-310f64.ln());
        assert_eq!(special[5], 2f64.ln());
    }
}
