//! The report's statistics: Wilson score interval of a success rate, a metric's summary
//! (mean, sd and quantiles through statrs), and seeded percentile-bootstrap intervals of a
//! median. Pure and deterministic: the bootstrap draws from the core's seeded streams.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};
use statrs::statistics::{Data, Median, OrderStatistics, Statistics};

use crate::core::rng::SimRng;

/// Resamples of every bootstrap interval.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// z for a two-sided 95 % interval: Φ⁻¹(0.975).
pub fn z95() -> f64 {
    Normal::standard().inverse_cdf(0.975)
}

/// Wilson score interval of `successes` in `n` trials at normal quantile `z`
/// (Wilson 1927; Newcombe 1998, method 3); `None` for n = 0.
pub fn wilson(successes: u64, n: u64, z: f64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let centre = p + z2 / (2.0 * n);
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    let denom = 1.0 + z2 / n;
    Some((
        ((centre - half) / denom).max(0.0),
        ((centre + half) / denom).min(1.0),
    ))
}

/// A metric over a group's runs (those that have it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Described {
    /// Runs that have the metric.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1; null for one value).
    pub sd: Option<f64>,
    /// 5th percentile (Hyndman and Fan's type 8, statrs).
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Percentile-bootstrap 95 % interval of the median.
    pub median_ci95: (f64, f64),
}

/// Percentile-bootstrap 95 % interval of the median of `xs` (non-empty), resampling with
/// draws from `rng` (Efron and Tibshirani 1993, ch. 13).
pub fn bootstrap_median_ci(xs: &[f64], rng: &mut SimRng) -> (f64, f64) {
    use rand::RngExt;
    let n = xs.len();
    let mut sample = vec![0.0; n];
    let mut medians = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for x in sample.iter_mut() {
            // Multiply-shift index, written out so the draws never depend on a library's
            // choice of algorithm.
            let k = ((rng.random::<u64>() as u128 * n as u128) >> 64) as usize;
            *x = xs[k];
        }
        medians.push(Data::new(sample.as_mut_slice()).median());
    }
    let mut m = Data::new(medians);
    (m.quantile(0.025), m.quantile(0.975))
}

/// Mean, sd, quantiles and the bootstrap interval of the median; `None` for no values.
pub fn describe(xs: &[f64], rng: &mut SimRng) -> Option<Described> {
    if xs.is_empty() {
        return None;
    }
    let mut data = Data::new(xs.to_vec());
    Some(Described {
        n: xs.len(),
        mean: xs.mean(),
        sd: (xs.len() > 1).then(|| xs.std_dev()),
        p5: data.quantile(0.05),
        p50: data.median(),
        p95: data.quantile(0.95),
        median_ci95: bootstrap_median_ci(xs, rng),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_newcombe_1998_table_i() {
        // Newcombe, Statist. Med. 17 (1998) 857-872, Table I, method 3 (score, no correction).
        let cases = [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ];
        for (r, n, lo, hi) in cases {
            let (a, b) = wilson(r, n, z95()).unwrap();
            assert!(
                (a - lo).abs() < 5e-5 && (b - hi).abs() < 5e-5,
                "{r}/{n}: {a} {b}"
            );
        }
        assert_eq!(wilson(0, 0, z95()), None);
        assert!((z95() - 1.959964).abs() < 1e-6);
    }

    #[test]
    fn quantiles_follow_hyndman_fan_type_8() {
        // Type 8 on 1..=10: h = (n + 1/3) p + 1/3; p = 0.05 gives h = 0.85 (below 1: the
        // minimum), p = 0.95 gives h = 10.15 (the maximum), the median 5.5.
        let xs: Vec<f64> = (1..=10).map(f64::from).collect();
        let d = describe(&xs, &mut crate::core::rng::stream(1, 0)).unwrap();
        assert_eq!((d.p5, d.p50, d.p95), (1.0, 5.5, 10.0));
        assert!((d.mean - 5.5).abs() < 1e-12);
        // Sample sd of 1..10: sqrt(55 / 6).
        assert!((d.sd.unwrap() - (55.0f64 / 6.0).sqrt()).abs() < 1e-12);
        let xs: Vec<f64> = (1..=100).map(f64::from).collect();
        let d = describe(&xs, &mut crate::core::rng::stream(1, 0)).unwrap();
        // h = 100.333 × 0.05 + 0.333 = 5.35: x5 + 0.35 (x6 - x5).
        assert!((d.p5 - 5.35).abs() < 1e-9, "{}", d.p5);
    }

    #[test]
    fn the_bootstrap_interval_is_seeded_and_covers_the_median() {
        let xs: Vec<f64> = (0..101).map(|k| (k as f64 * 0.37).sin() * 10.0).collect();
        let a = bootstrap_median_ci(&xs, &mut crate::core::rng::stream(3, 9));
        let b = bootstrap_median_ci(&xs, &mut crate::core::rng::stream(3, 9));
        assert_eq!(a, b);
        // The interval's ends are order statistics, so nearby seeds may share them; across
        // many seeds they must move.
        let others: Vec<(f64, f64)> = (10..30)
            .map(|s| bootstrap_median_ci(&xs, &mut crate::core::rng::stream(s, 9)))
            .collect();
        assert!(others.iter().any(|o| *o != a), "{others:?}");
        let median = Data::new(xs.clone()).median();
        assert!(a.0 < median && median < a.1, "{a:?} around {median}");
        // A constant sample has a degenerate interval.
        let flat = bootstrap_median_ci(&[2.0; 9], &mut crate::core::rng::stream(3, 9));
        assert_eq!(flat, (2.0, 2.0));
        // The median of n samples of a standard normal has sd about 1.2533 / sqrt(n); the
        // 95 % interval's width is near 2 × 1.96 × that.
        let normal = Normal::standard();
        let n = 401;
        let xs: Vec<f64> = (0..n)
            .map(|k| normal.inverse_cdf((k as f64 + 0.5) / n as f64))
            .collect();
        let (lo, hi) = bootstrap_median_ci(&xs, &mut crate::core::rng::stream(5, 0));
        let expected = 2.0 * 1.96 * 1.2533 / (n as f64).sqrt();
        assert!(
            ((hi - lo) / expected - 1.0).abs() < 0.25,
            "{} vs {expected}",
            hi - lo
        );
    }
}
