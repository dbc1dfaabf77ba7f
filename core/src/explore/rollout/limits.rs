//! State limits: the list's test ([`super::Problem::inside_limits`]) and the same limits as a
//! per-component box for the fused loops' branch-free test.

/// Whether x is inside every (index, lower, upper) box of `limits` (false on NaN in a limited
/// component).
#[inline(always)]
pub(super) fn inside_list(limits: &[(usize, f64, f64)], x: &[f64]) -> bool {
    limits.iter().all(|&(i, lo, hi)| x[i] >= lo && x[i] <= hi)
}

/// The state limits per component: `lo[i]`, `hi[i]` the intersection of every limit on
/// component i, `on[i]` whether it has one. x is inside every limit of the list exactly when
/// every limited component lies in its intersection ([`LimitBox::inside_n`]): for a component
/// with limits (l₁, h₁), …, (lₘ, hₘ), xᵢ ≥ every lⱼ and ≤ every hⱼ is xᵢ ≥ max lⱼ and ≤ min hⱼ,
/// and a NaN fails both forms; a component without limits is not looked at by either.
#[derive(Debug, Clone, Default)]
pub struct LimitBox {
    lo: Vec<f64>,
    hi: Vec<f64>,
    on: Vec<bool>,
}

impl LimitBox {
    /// The box of `limits` ((index < nx, lower, upper) with non-NaN bounds) for nx states.
    pub fn new(nx: usize, limits: &[(usize, f64, f64)]) -> Self {
        let mut b = Self {
            lo: vec![f64::NEG_INFINITY; nx],
            hi: vec![f64::INFINITY; nx],
            on: vec![false; nx],
        };
        for &(i, lo, hi) in limits {
            b.lo[i] = b.lo[i].max(lo);
            b.hi[i] = b.hi[i].min(hi);
            b.on[i] = true;
        }
        b
    }

    /// Whether any component has a limit.
    pub fn any(&self) -> bool {
        self.on.contains(&true)
    }

    /// The box with nx = N fixed at compile time: (lo, hi, on), copied once per run of steps.
    pub(crate) fn fixed<const N: usize>(&self) -> ([f64; N], [f64; N], [bool; N]) {
        let lo = self.lo.as_slice().try_into().expect("length N");
        let hi = self.hi.as_slice().try_into().expect("length N");
        let on = self.on.as_slice().try_into().expect("length N");
        (lo, hi, on)
    }

    /// Whether x is inside the box (the list's test, [`super::Problem::inside_limits`]), without
    /// branches: every component is compared and the results combined.
    #[inline(always)]
    pub(crate) fn inside_n<const N: usize>(
        x: &[f64; N],
        (lo, hi, on): &([f64; N], [f64; N], [bool; N]),
    ) -> bool {
        let mut inside = true;
        for i in 0..N {
            inside &= !on[i] | ((x[i] >= lo[i]) & (x[i] <= hi[i]));
        }
        inside
    }
}

#[cfg(test)]
mod tests {
    use super::{inside_list, LimitBox};
    use crate::splitmix::SplitMix64;

    /// Guards the fused free steps' branch-free limit test: for lists with several limits on
    /// one component, components without one, and states with NaN (limited or not), ±∞ and
    /// values on the bounds, the box decides as the list does.
    #[test]
    fn the_state_limit_box_decides_as_the_list_of_limits_does() {
        const N: usize = 4;
        let mut rng = SplitMix64::new(7);
        let mut u = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let specials = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0];
        let (mut inside, mut outside) = (0, 0);
        for case in 0..4000 {
            let mut limits = Vec::new();
            for _ in 0..(case % 5) {
                let i = (u() * N as f64) as usize % N;
                let lo = -2.0 * u();
                limits.push((i, lo, lo + 0.1 + 2.0 * u()));
            }
            let b = LimitBox::new(N, &limits);
            let lim = b.fixed::<N>();
            for _ in 0..8 {
                let mut x = [0.0f64; N];
                for (i, xi) in x.iter_mut().enumerate() {
                    let r = u();
                    *xi = if r < 0.1 {
                        specials[(u() * 5.0) as usize % 5]
                    } else if r < 0.3 {
                        // On a bound of a limit of this component, if it has one.
                        limits.iter().find(|l| l.0 == i).map_or(0.5, |l| {
                            if u() < 0.5 {
                                l.1
                            } else {
                                l.2
                            }
                        })
                    } else {
                        -3.0 + 6.0 * u()
                    };
                }
                let list = inside_list(&limits, &x);
                assert_eq!(
                    LimitBox::inside_n::<N>(&x, &lim),
                    list,
                    "limits {limits:?}, x {x:?}"
                );
                assert!(b.any() || list);
                if list {
                    inside += 1;
                } else {
                    outside += 1;
                }
            }
        }
        // Both outcomes are exercised.
        assert!(
            inside > 1000 && outside > 1000,
            "{inside} inside, {outside} outside"
        );
    }
}
