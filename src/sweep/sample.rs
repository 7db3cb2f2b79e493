//! The points of a sweep: each swept parameter's values, combined by grid, zip, Latin
//! hypercube, Sobol or independent draws. Every draw comes from the spec's master seed
//! through the core's seeded streams, so point p is the same on any machine and thread.

use rand::RngExt;
use serde_json::Value;
use statrs::distribution::{ContinuousCDF, Normal};

use crate::core::rng::{self, SimRng};

use super::spec::{Combine, Parameter, Scale, SweepSpec};

/// Largest number of parameters a Sobol sweep may have (the dimensions of the sequence).
pub const MAX_SOBOL_DIMENSIONS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// A parameter's value at one point, before it is written into the scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum Sampled {
    /// A value from a `values` list, written as given.
    Json(Value),
    /// A number from a range or a distribution (rounded where the scenario holds an integer).
    Number(f64),
}

/// How one parameter's values are given, checked.
enum Source {
    List(Vec<Sampled>),
    Uniform(f64, f64),
    LogUniform(f64, f64),
    Normal(f64, f64),
}

fn source(i: usize, p: &Parameter) -> Result<Source, String> {
    let at = format!("parameters[{i}]");
    let given = [
        p.values.is_some(),
        p.range.is_some(),
        p.uniform.is_some(),
        p.normal.is_some(),
        p.log_uniform.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err(format!(
            "{at}: give exactly one of values, range, uniform, normal or log_uniform"
        ));
    }
    let finite = |field: &str, x: f64| {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{at}.{field}: must be a finite number"))
        }
    };
    if let Some(values) = &p.values {
        if values.is_empty() {
            return Err(format!("{at}.values: must list at least one value"));
        }
        return Ok(Source::List(
            values.iter().cloned().map(Sampled::Json).collect(),
        ));
    }
    if let Some(r) = &p.range {
        let (from, to) = (finite("range.from", r.from)?, finite("range.to", r.to)?);
        if r.count == 0 {
            return Err(format!("{at}.range.count: must be at least 1"));
        }
        if r.scale == Scale::Log && (from <= 0.0 || to <= 0.0) {
            return Err(format!(
                "{at}.range: a log scale needs from and to above 0, got {from} and {to}"
            ));
        }
        if r.count > super::spec::MAX_RUNS {
            return Err(format!(
                "{at}.range.count: at most {}",
                super::spec::MAX_RUNS
            ));
        }
        let n = r.count;
        let values = (0..n)
            .map(|k| {
                let f = if n == 1 {
                    0.0
                } else {
                    k as f64 / (n - 1) as f64
                };
                let x = match (k + 1 == n && n > 1, r.scale) {
                    (true, _) => to,
                    (false, Scale::Linear) => from + f * (to - from),
                    (false, Scale::Log) => (from.ln() + f * (to.ln() - from.ln())).exp(),
                };
                Sampled::Number(x)
            })
            .collect();
        return Ok(Source::List(values));
    }
    if let Some(b) = &p.uniform {
        let (from, to) = (finite("uniform.from", b.from)?, finite("uniform.to", b.to)?);
        if from > to {
            return Err(format!("{at}.uniform: from ({from}) is above to ({to})"));
        }
        return Ok(Source::Uniform(from, to));
    }
    if let Some(b) = &p.log_uniform {
        let (from, to) = (
            finite("log_uniform.from", b.from)?,
            finite("log_uniform.to", b.to)?,
        );
        if from <= 0.0 || from > to {
            return Err(format!(
                "{at}.log_uniform: needs 0 < from <= to, got from {from} and to {to}"
            ));
        }
        return Ok(Source::LogUniform(from, to));
    }
    let n = p.normal.as_ref().expect("one source is given");
    let (mean, sd) = (finite("normal.mean", n.mean)?, finite("normal.sd", n.sd)?);
    if sd < 0.0 {
        return Err(format!("{at}.normal.sd: must be at least 0, got {sd}"));
    }
    Ok(Source::Normal(mean, sd))
}

impl Source {
    fn kind(&self) -> &'static str {
        match self {
            Source::List(_) => "values",
            Source::Uniform(..) => "uniform",
            Source::LogUniform(..) => "log_uniform",
            Source::Normal(..) => "normal",
        }
    }

    /// The value at quantile `u` in (0, 1): a list is cut into equal strata.
    fn at(&self, u: f64) -> Sampled {
        match self {
            Source::List(values) => {
                let k = ((u * values.len() as f64) as usize).min(values.len() - 1);
                values[k].clone()
            }
            Source::Uniform(from, to) => Sampled::Number(from + u * (to - from)),
            Source::LogUniform(from, to) => {
                Sampled::Number((from.ln() + u * (to.ln() - from.ln())).exp())
            }
            Source::Normal(mean, sd) => {
                if *sd == 0.0 {
                    return Sampled::Number(*mean);
                }
                let normal = Normal::new(*mean, *sd).expect("sd > 0 and finite");
                Sampled::Number(normal.inverse_cdf(u))
            }
        }
    }
}

/// A uniform draw in the open interval (0, 1): 53 random bits, centred in their cell.
fn open01(rng: &mut SimRng) -> f64 {
    ((rng.random::<u64>() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// A uniform index below `n` (multiply-shift; written out so the draw never depends on a
/// library's choice of algorithm).
fn below(rng: &mut SimRng, n: u64) -> u64 {
    ((rng.random::<u64>() as u128 * n as u128) >> 64) as u64
}

/// Stream ids of the sampling: one per parameter (Latin hypercube) or per point (random).
const LHS_STREAMS: u64 = 0;
const RANDOM_STREAMS: u64 = 1 << 32;

/// How many points [`points`] makes of a spec, counted without making them (the server
/// refuses a sweep over its limit before it takes the memory); `None` when the spec is
/// invalid in a way `points` reports, or the count passes `u64`.
pub fn point_count(spec: &SweepSpec) -> Option<u64> {
    if spec.combine.samples_points() {
        return spec.samples;
    }
    let mut lengths = spec.parameters.iter().map(|p| match (&p.values, &p.range) {
        (Some(v), None) => Some(v.len() as u64),
        (None, Some(r)) => Some(r.count),
        _ => None,
    });
    match spec.combine {
        Combine::Zip => lengths.try_fold(1, |n: u64, l| Some(n.max(l?))),
        _ => lengths.try_fold(1, |n: u64, l| n.checked_mul(l?)),
    }
}

/// Every point's parameter values, in point order. Errors name the spec field.
pub fn points(spec: &SweepSpec) -> Result<Vec<Vec<Sampled>>, String> {
    let sources: Vec<Source> = spec
        .parameters
        .iter()
        .enumerate()
        .map(|(i, p)| source(i, p))
        .collect::<Result<_, _>>()?;
    let combine = spec.combine;
    match (combine.samples_points(), spec.samples) {
        (true, None) => {
            return Err(format!(
                "samples: combine {} needs the number of points (\"samples\": n)",
                combine.as_str()
            ));
        }
        (true, Some(0)) => return Err("samples: must be at least 1".into()),
        (true, Some(n)) if n > super::spec::MAX_RUNS => {
            return Err(format!("samples: at most {}", super::spec::MAX_RUNS));
        }
        (false, Some(_)) => {
            return Err(format!(
                "samples: combine {} takes its points from the values; samples is for lhs, sobol and random",
                combine.as_str()
            ));
        }
        _ => {}
    }
    if !combine.samples_points() {
        for (i, s) in sources.iter().enumerate() {
            if !matches!(s, Source::List(_)) {
                return Err(format!(
                    "parameters[{i}]: {} draws values, which needs combine lhs, sobol or random (grid and zip take values or range)",
                    s.kind()
                ));
            }
        }
    }
    let lists = || {
        sources.iter().map(|s| match s {
            Source::List(v) => v,
            _ => unreachable!("checked above"),
        })
    };
    match combine {
        Combine::Grid => {
            let mut count: u64 = 1;
            for v in lists() {
                count = count
                    .checked_mul(v.len() as u64)
                    .filter(|c| *c <= super::spec::MAX_RUNS)
                    .ok_or_else(|| {
                        format!(
                            "parameters: the grid has more than {} points",
                            super::spec::MAX_RUNS
                        )
                    })?;
            }
            let lists: Vec<&Vec<Sampled>> = lists().collect();
            Ok((0..count)
                .map(|mut p| {
                    // Mixed radix with the first parameter slowest.
                    let mut point = vec![Sampled::Number(0.0); lists.len()];
                    for (slot, list) in point.iter_mut().zip(&lists).rev() {
                        let n = list.len() as u64;
                        *slot = list[(p % n) as usize].clone();
                        p /= n;
                    }
                    point
                })
                .collect())
        }
        Combine::Zip => {
            let lists: Vec<&Vec<Sampled>> = lists().collect();
            let Some(first) = lists.first() else {
                return Ok(vec![Vec::new()]);
            };
            if let Some(i) = lists.iter().position(|l| l.len() != first.len()) {
                return Err(format!(
                    "parameters[{i}]: zip needs lists of one length; parameters[0] has {} values, parameters[{i}] has {}",
                    first.len(),
                    lists[i].len()
                ));
            }
            Ok((0..first.len())
                .map(|k| lists.iter().map(|l| l[k].clone()).collect())
                .collect())
        }
        Combine::Lhs => {
            let n = spec.samples.expect("checked above");
            let mut columns = Vec::with_capacity(sources.len());
            for (d, s) in sources.iter().enumerate() {
                let mut rng = rng::stream(spec.seed, LHS_STREAMS + d as u64);
                // Fisher-Yates: stratum of each point for this parameter.
                let mut strata: Vec<u64> = (0..n).collect();
                for i in (1..n).rev() {
                    let j = below(&mut rng, i + 1);
                    strata.swap(i as usize, j as usize);
                }
                let column: Vec<Sampled> = strata
                    .iter()
                    .map(|&k| s.at((k as f64 + open01(&mut rng)) / n as f64))
                    .collect();
                columns.push(column);
            }
            Ok((0..n as usize)
                .map(|p| columns.iter().map(|c| c[p].clone()).collect())
                .collect())
        }
        Combine::Sobol => {
            let n = spec.samples.expect("checked above");
            if sources.len() > MAX_SOBOL_DIMENSIONS {
                return Err(format!(
                    "parameters: sobol takes at most {MAX_SOBOL_DIMENSIONS} parameters"
                ));
            }
            if n > u32::MAX as u64 {
                return Err(format!("samples: sobol takes at most {}", u32::MAX));
            }
            // The sequence's own seed is 32 bits: fold the master seed's halves together.
            let seed = (spec.seed ^ (spec.seed >> 32)) as u32;
            Ok((0..n as u32)
                .map(|p| {
                    sources
                        .iter()
                        .enumerate()
                        .map(|(d, s)| {
                            // The sequence gives multiples of 2^-24; the cell centre is in (0, 1).
                            let x = sobol_burley::sample(p, d as u32, seed) as f64;
                            s.at((x + 0.5 / (1u64 << 24) as f64).min(1.0 - f64::EPSILON))
                        })
                        .collect()
                })
                .collect())
        }
        Combine::Random => {
            let n = spec.samples.expect("checked above");
            Ok((0..n)
                .map(|p| {
                    let mut rng = rng::stream(spec.seed, RANDOM_STREAMS + p);
                    sources.iter().map(|s| s.at(open01(&mut rng))).collect()
                })
                .collect())
        }
    }
}
