//! `report.json` and `report.md`: per group (controller × point) the outcome counts, the
//! success rate with its Wilson interval and each metric's summary; per point and pair of
//! controllers the paired comparison on the same seeds.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::core::rng;

use super::plan::Plan;
use super::record::{METRICS, RunRecord};
use super::stats::{self, Described};

/// The verdicts, in the order the report counts them.
pub const OUTCOMES: [&str; 4] = ["held", "violated", "unsettled", "failed"];

/// Stream ids of the bootstrap (apart from the sampling's).
const GROUP_STREAMS: u64 = 1 << 48;
const COMPARISON_STREAMS: u64 = 1 << 49;

/// One controller at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// Controller label.
    pub controller: String,
    /// Point index.
    pub point: u64,
    /// The swept parameters' values at the point, by pointer.
    pub parameters: BTreeMap<String, Value>,
    /// Runs in the group.
    pub runs: u64,
    /// Runs per verdict.
    pub outcomes: BTreeMap<String, u64>,
    /// Fraction of runs that held their bounds and settled.
    pub success_rate: f64,
    /// Wilson 95 % interval of the success rate.
    pub success_ci95: (f64, f64),
    /// Each metric over the runs that have it.
    pub metrics: BTreeMap<String, Option<Described>>,
}

/// Controller `a` against `b` at one point, seed by seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Point index.
    pub point: u64,
    /// The swept parameters' values at the point.
    pub parameters: BTreeMap<String, Value>,
    /// First controller.
    pub a: String,
    /// Second controller.
    pub b: String,
    /// Seeds both ran.
    pub seeds: u64,
    /// Seeds where both settled.
    pub both_settled: u64,
    /// Seeds where only `a` settled.
    pub only_a_settled: u64,
    /// Seeds where only `b` settled.
    pub only_b_settled: u64,
    /// Of the seeds where both settled, the fraction where `a` settled strictly faster.
    pub fraction_a_faster: Option<f64>,
    /// Median of settling time a − b over those seeds, s.
    pub median_difference_s: Option<f64>,
    /// Percentile-bootstrap 95 % interval of that median.
    pub median_difference_ci95: Option<(f64, f64)>,
    /// Seeds where `a` held and `b` did not, and the other way round.
    pub only_a_held: u64,
    /// Seeds where `b` held and `a` did not.
    pub only_b_held: u64,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The spec's name.
    pub name: Option<String>,
    /// The spec's hash.
    pub spec_sha256: String,
    /// Runs reported.
    pub runs: u64,
    /// Runs per verdict, all groups together.
    pub outcomes: BTreeMap<String, u64>,
    /// Controller × point, points in order, controllers in the spec's order.
    pub groups: Vec<Group>,
    /// Every pair of controllers at every point.
    pub comparisons: Vec<Comparison>,
}

fn counts<'a>(records: impl Iterator<Item = &'a RunRecord>) -> BTreeMap<String, u64> {
    let mut c: BTreeMap<String, u64> = OUTCOMES.iter().map(|o| (o.to_string(), 0)).collect();
    for r in records {
        *c.entry(r.outcome.clone()).or_default() += 1;
    }
    c
}

fn parameters(plan: &Plan, r: &RunRecord) -> BTreeMap<String, Value> {
    plan.pointers()
        .iter()
        .map(|p| p.to_string())
        .zip(r.values.iter().cloned())
        .collect()
}

/// The report of `records` (one per run, any subset of the plan's runs, in run order).
pub fn build(plan: &Plan, records: &[RunRecord]) -> Report {
    let labels = plan.controller_labels();
    let mut by_group: BTreeMap<(u64, usize), Vec<&RunRecord>> = BTreeMap::new();
    for r in records {
        let c = labels.iter().position(|l| *l == r.controller).unwrap_or(0);
        by_group.entry((r.point, c)).or_default().push(r);
    }
    let z = stats::z95();
    let seed = plan.spec().seed;
    let mut groups = Vec::new();
    for (g, ((point, c), runs)) in by_group.iter().enumerate() {
        let outcomes = counts(runs.iter().copied());
        let n = runs.len() as u64;
        let held = outcomes["held"];
        let metrics = METRICS
            .iter()
            .enumerate()
            .map(|(m, name)| {
                let xs: Vec<f64> = runs.iter().filter_map(|r| r.metrics.get(name)).collect();
                let mut stream = rng::stream(seed, GROUP_STREAMS + (g as u64) * 64 + m as u64);
                (name.to_string(), stats::describe(&xs, &mut stream))
            })
            .collect();
        groups.push(Group {
            controller: labels[*c].to_owned(),
            point: *point,
            parameters: parameters(plan, runs[0]),
            runs: n,
            outcomes,
            success_rate: held as f64 / n as f64,
            success_ci95: stats::wilson(held, n, z).expect("a group has runs"),
            metrics,
        });
    }
    let mut comparisons = Vec::new();
    let points: Vec<u64> = {
        let mut p: Vec<u64> = by_group.keys().map(|(p, _)| *p).collect();
        p.dedup();
        p
    };
    for point in points {
        for a in 0..labels.len() {
            for b in a + 1..labels.len() {
                let (Some(ra), Some(rb)) = (by_group.get(&(point, a)), by_group.get(&(point, b)))
                else {
                    continue;
                };
                let by_seed: BTreeMap<u64, &RunRecord> = rb.iter().map(|r| (r.seed, *r)).collect();
                let pairs: Vec<(&RunRecord, &RunRecord)> = ra
                    .iter()
                    .filter_map(|x| by_seed.get(&x.seed).map(|y| (*x, *y)))
                    .collect();
                let settle = |r: &RunRecord| r.metrics.settling_time_s;
                let diffs: Vec<f64> = pairs
                    .iter()
                    .filter_map(|(x, y)| Some(settle(x)? - settle(y)?))
                    .collect();
                let faster = diffs.iter().filter(|d| **d < 0.0).count();
                let mut stream = rng::stream(
                    seed,
                    COMPARISON_STREAMS + point * 4096 + (a * 64 + b) as u64,
                );
                let described = stats::describe(&diffs, &mut stream);
                comparisons.push(Comparison {
                    point,
                    parameters: parameters(plan, ra[0]),
                    a: labels[a].to_owned(),
                    b: labels[b].to_owned(),
                    seeds: pairs.len() as u64,
                    both_settled: diffs.len() as u64,
                    only_a_settled: pairs
                        .iter()
                        .filter(|(x, y)| settle(x).is_some() && settle(y).is_none())
                        .count() as u64,
                    only_b_settled: pairs
                        .iter()
                        .filter(|(x, y)| settle(x).is_none() && settle(y).is_some())
                        .count() as u64,
                    fraction_a_faster: (!diffs.is_empty())
                        .then(|| faster as f64 / diffs.len() as f64),
                    median_difference_s: described.as_ref().map(|d| d.p50),
                    median_difference_ci95: described.as_ref().map(|d| d.median_ci95),
                    only_a_held: pairs
                        .iter()
                        .filter(|(x, y)| x.outcome == "held" && y.outcome != "held")
                        .count() as u64,
                    only_b_held: pairs
                        .iter()
                        .filter(|(x, y)| x.outcome != "held" && y.outcome == "held")
                        .count() as u64,
                });
            }
        }
    }
    Report {
        name: plan.spec().name.clone(),
        spec_sha256: plan.hash().to_owned(),
        runs: records.len() as u64,
        outcomes: counts(records.iter()),
        groups,
        comparisons,
    }
}

fn params_text(p: &BTreeMap<String, Value>) -> String {
    if p.is_empty() {
        return "—".into();
    }
    p.iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn g4(x: f64) -> String {
    format!("{x:.4}")
}

/// The report as Markdown: the success table, each metric's summary, the comparisons.
pub fn markdown(r: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Sweep report{}\n",
        r.name
            .as_deref()
            .map(|n| format!(": {n}"))
            .unwrap_or_default()
    );
    let _ = writeln!(
        out,
        "{} runs (spec sha256 `{}`): {}.\n",
        r.runs,
        r.spec_sha256,
        OUTCOMES
            .iter()
            .map(|o| format!("{} {o}", r.outcomes.get(*o).copied().unwrap_or(0)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        out,
        "Success = the run held its bounds and every formation phase settled; intervals are 95 % (Wilson for rates, percentile bootstrap with {} resamples for medians).\n",
        stats::BOOTSTRAP_RESAMPLES
    );
    let _ = writeln!(out, "## Outcomes\n");
    let _ = writeln!(
        out,
        "| controller | parameters | runs | held | violated | unsettled | failed | success rate [95 % CI] | median settling s [95 % CI] |"
    );
    let _ = writeln!(
        out,
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- | --- |"
    );
    for g in &r.groups {
        let settle = match &g.metrics["settling_time_s"] {
            Some(d) => format!(
                "{:.2} [{:.2}, {:.2}] (n = {})",
                d.p50, d.median_ci95.0, d.median_ci95.1, d.n
            ),
            None => "none settled".into(),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {:.3} [{:.3}, {:.3}] | {} |",
            g.controller,
            params_text(&g.parameters),
            g.runs,
            g.outcomes["held"],
            g.outcomes["violated"],
            g.outcomes["unsettled"],
            g.outcomes["failed"],
            g.success_rate,
            g.success_ci95.0,
            g.success_ci95.1,
            settle
        );
    }
    if !r.comparisons.is_empty() {
        let _ = writeln!(out, "\n## Paired comparisons (same seeds)\n");
        let _ = writeln!(
            out,
            "| A vs B | parameters | seeds | both settled | A faster | median A − B, s [95 % CI] | only A held | only B held |"
        );
        let _ = writeln!(
            out,
            "| --- | --- | ---: | ---: | ---: | --- | ---: | ---: |"
        );
        for c in &r.comparisons {
            let diff = match (c.median_difference_s, c.median_difference_ci95) {
                (Some(m), Some((lo, hi))) => format!("{m:.3} [{lo:.3}, {hi:.3}]"),
                _ => "—".into(),
            };
            let faster = c
                .fraction_a_faster
                .map_or("—".into(), |f| format!("{:.1} %", f * 100.0));
            let _ = writeln!(
                out,
                "| {} vs {} | {} | {} | {} | {} | {} | {} | {} |",
                c.a,
                c.b,
                params_text(&c.parameters),
                c.seeds,
                c.both_settled,
                faster,
                diff,
                c.only_a_held,
                c.only_b_held
            );
        }
    }
    let _ = writeln!(out, "\n## Metrics\n");
    for g in &r.groups {
        let _ = writeln!(
            out,
            "### {} · {}\n",
            g.controller,
            params_text(&g.parameters)
        );
        let _ = writeln!(
            out,
            "| metric | n | mean | sd | p5 | p50 | p95 | median 95 % CI |"
        );
        let _ = writeln!(
            out,
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"
        );
        for name in METRICS {
            match &g.metrics[name] {
                Some(d) => {
                    let _ = writeln!(
                        out,
                        "| {name} | {} | {} | {} | {} | {} | {} | [{}, {}] |",
                        d.n,
                        g4(d.mean),
                        d.sd.map_or("—".into(), g4),
                        g4(d.p5),
                        g4(d.p50),
                        g4(d.p95),
                        g4(d.median_ci95.0),
                        g4(d.median_ci95.1)
                    );
                }
                None => {
                    let _ = writeln!(out, "| {name} | 0 | — | — | — | — | — | — |");
                }
            }
        }
        out.push('\n');
    }
    out
}
