//! Quantiles of the normal and Student's t distributions, for limits set
//! from a stated error rate (the control chart's) rather than a fixed
//! number of standard errors; and the sampling interval of a sample's
//! quantile, for figures judged against a band.

/// The standard normal quantile Φ⁻¹(p), 0 < p < 1 (Acklam's rational
/// approximation, relative error below 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The standard normal distribution function Φ(x) (the complementary
/// error function of Numerical Recipes, relative error below 1.2e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let upper = 0.5 * t * poly.exp();
    if x >= 0.0 { 1.0 - upper } else { upper }
}

/// P(X > a, Y > b) for standard normals of correlation `rho` (|rho| < 1),
/// by Simpson's rule over X's upper tail.
pub fn bivariate_upper(a: f64, b: f64, rho: f64) -> f64 {
    let s = (1.0 - rho * rho).sqrt();
    let density = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let f = |x: f64| density(x) * (1.0 - normal_cdf((b - rho * x) / s));
    let (lo, hi) = (a, a.max(0.0) + 8.5);
    let n = 160;
    let h = (hi - lo) / n as f64;
    let mut sum = f(lo) + f(hi);
    for i in 1..n {
        sum += f(lo + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    sum * h / 3.0
}

/// The limit k at which a statistic that is standard normal each night,
/// with correlation `rho` between consecutive nights, first crosses ±k
/// with probability `rate` per night: the chance of being beyond less the
/// chance of having been beyond the night before too. For `rho` = 0 it is
/// the two-sided normal quantile.
pub fn crossing_limit(rate: f64, rho: f64) -> f64 {
    let rho = rho.clamp(-0.999, 0.999);
    let crossing = |k: f64| {
        let beyond = 2.0 * (1.0 - normal_cdf(k));
        let both = 2.0 * (bivariate_upper(k, k, rho) + bivariate_upper(k, k, -rho));
        beyond - both
    };
    let (mut lo, mut hi) = (0.0, 8.0);
    for _ in 0..36 {
        let m = 0.5 * (lo + hi);
        if crossing(m) > rate {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// A distribution-free 95 % interval for the `q` quantile of the
/// distribution a sample (`sorted`, ascending) was drawn from: the order
/// statistics x₍ⱼ₎ and x₍ₖ₎ between which the count of values below the
/// quantile, binomial (n, q), lies with at least 95 % probability (2.5 %
/// in each tail). A median or 95th percentile of a few hundred values moves
/// by a tenth of itself from sample to sample, so a figure is judged
/// against a band by this interval. NaN for an empty sample.
pub fn quantile_interval(sorted: &[f64], q: f64) -> [f64; 2] {
    let n = sorted.len();
    if n == 0 {
        return [f64::NAN; 2];
    }
    if q <= 0.0 || q >= 1.0 {
        let x = if q <= 0.0 { sorted[0] } else { sorted[n - 1] };
        return [x, x];
    }
    // P(B ≤ b) by the pmf's recurrence in logs, which does not underflow
    // where the mass is.
    let step = q.ln() - (1.0 - q).ln();
    let mut ln_pmf = n as f64 * (1.0 - q).ln();
    let (mut cdf, mut lo, mut hi) = (0.0, None, n);
    for b in 0..=n {
        cdf += ln_pmf.exp();
        // j: the largest rank with P(B ≤ j − 1) ≤ 2.5 %.
        if lo.is_none() && cdf > 0.025 {
            lo = Some(b.max(1));
        }
        // k: the smallest rank with P(B ≤ k − 1) ≥ 97.5 %.
        if cdf >= 0.975 {
            hi = (b + 1).min(n);
            break;
        }
        ln_pmf += ((n - b) as f64 / (b + 1) as f64).ln() + step;
    }
    [sorted[lo.unwrap_or(1) - 1], sorted[hi - 1]]
}

/// Student's t quantile with `dof` degrees of freedom (Hill's 1970
/// expansion, algorithm 396; it agrees with the printed tables to their
/// three decimals from 1 degree of freedom on).
pub fn t_quantile(p: f64, dof: f64) -> f64 {
    if !dof.is_finite() || dof > 1e6 {
        return normal_quantile(p);
    }
    let upper = p > 0.5;
    let two_tail = 2.0 * if upper { 1.0 - p } else { p };
    let t = hill(two_tail, dof);
    if upper { t } else { -t }
}

/// Hill's two-tailed t quantile: |t| exceeded with probability `p`.
fn hill(p: f64, n: f64) -> f64 {
    use std::f64::consts::FRAC_PI_2;
    if (n - 2.0).abs() < 1e-12 {
        return (2.0 / (p * (2.0 - p)) - 2.0).sqrt();
    }
    if (n - 1.0).abs() < 1e-12 {
        let a = p * FRAC_PI_2;
        return a.cos() / a.sin();
    }
    let a = 1.0 / (n - 0.5);
    let b = 48.0 / (a * a);
    let mut c = ((20700.0 * a / b - 98.0) * a - 16.0) * a + 96.36;
    let d = ((94.5 / (b + c) - 3.0) / b + 1.0) * (a * FRAC_PI_2).sqrt() * n;
    let mut x = d * p;
    let mut y = x.powf(2.0 / n);
    if y > 0.05 + a {
        x = normal_quantile(0.5 * p);
        y = x * x;
        if n < 5.0 {
            c += 0.3 * (n - 4.5) * (x + 0.6);
        }
        c += (((0.05 * d * x - 5.0) * x - 7.0) * x - 2.0) * x + b;
        y = (((((0.4 * y + 6.3) * y + 36.0) * y + 94.5) / c - y - 3.0) / b + 1.0) * x;
        y = a * y * y;
        y = if y > 0.002 {
            y.exp() - 1.0
        } else {
            0.5 * y * y + y
        };
    } else {
        y = ((1.0 / (((n + 6.0) / (n * y) - 0.089 * d - 0.822) * (n + 2.0) * 3.0)
            + 0.5 / (n + 4.0))
            * y
            - 1.0)
            * (n + 1.0)
            / (n + 2.0)
            + 1.0 / y;
    }
    (n * y).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of 150 uniform values, whose q quantile is q: the interval
    /// holds it in about 95 % of 2,000 samples, for the median and the 95th
    /// percentile alike, and narrows as the sample grows.
    #[test]
    fn a_quantiles_interval_holds_it_95_times_in_100() {
        let mut state = 0x9E37_79B9_7F4A_7C15_u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for q in [0.5, 0.95] {
            let mut held = 0;
            for _ in 0..2000 {
                let mut v: Vec<f64> = (0..150).map(|_| uniform()).collect();
                v.sort_by(f64::total_cmp);
                let [lo, hi] = quantile_interval(&v, q);
                held += (lo <= q && q <= hi) as usize;
            }
            assert!((1880..=1960).contains(&held), "q {q}: {held} of 2000");
        }
        let sorted: Vec<f64> = (0..10_000).map(|i| i as f64 / 10_000.0).collect();
        let [lo, hi] = quantile_interval(&sorted, 0.5);
        assert!(lo < 0.5 && hi > 0.5 && hi - lo < 0.025, "{lo} {hi}");
        assert!(quantile_interval(&[], 0.5)[0].is_nan());
    }

    /// Against the printed tables (two-sided 5 %, 1 %, 0.2 %).
    #[test]
    fn quantiles_match_the_tables() {
        for (p, z) in [(0.975, 1.959_964), (0.995, 2.575_829), (0.999, 3.090_232)] {
            assert!((normal_quantile(p) - z).abs() < 1e-6, "{p}");
            assert!((normal_quantile(1.0 - p) + z).abs() < 1e-6, "{p}");
        }
        for (p, n, t) in [
            (0.975, 1.0, 12.706),
            (0.975, 2.0, 4.303),
            (0.975, 5.0, 2.571),
            (0.995, 5.0, 4.032),
            (0.995, 10.0, 3.169),
            (0.999, 20.0, 3.552),
            (0.995, 120.0, 2.617),
        ] {
            assert!(
                (t_quantile(p, n) - t).abs() < 2e-3,
                "{p} {n}: {}",
                t_quantile(p, n)
            );
        }
        assert!((t_quantile(0.005, 5.0) + 4.032).abs() < 2e-3);
        for (x, p) in [
            (0.0, 0.5),
            (1.0, 0.841_344_7),
            (-2.0, 0.022_750_1),
            (3.0, 0.998_650_1),
        ] {
            assert!((normal_cdf(x) - p).abs() < 2e-7, "{x}");
        }
    }

    /// Independent: the product of the margins; ρ = 0.5 at 0: 1/4 + asin(ρ)/2π.
    #[test]
    fn bivariate_tails_match_closed_forms() {
        let p = 1.0 - normal_cdf(1.5);
        assert!((bivariate_upper(1.5, 1.5, 0.0) - p * p).abs() < 1e-6);
        let want = 0.25 + 0.5f64.asin() / std::f64::consts::TAU;
        assert!((bivariate_upper(0.0, 0.0, 0.5) - want).abs() < 1e-6);
    }

    /// Uncorrelated: the two-sided quantile. Correlated: a first crossing is
    /// rarer than being beyond, so the limit is nearer.
    #[test]
    fn crossing_limits() {
        let p = 0.005;
        let z = normal_quantile(1.0 - p / 2.0);
        // At ρ = 0 the night before is beyond too with probability p.
        let k0 = crossing_limit(p * (1.0 - p), 0.0);
        assert!((k0 - z).abs() < 1e-3, "{k0} {z}");
        let k7 = crossing_limit(p, 0.7);
        assert!(k7 < z - 0.03 && k7 > z - 0.3, "{k7}");
    }
}
