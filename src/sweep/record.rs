//! One finished run of a sweep: its identity, outcome and the metrics a sweep compares,
//! taken from the engine's summary; and `runs.csv`, one row per run.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::core::sim::{Outcome, Summary};

use super::plan::Run;

/// The per-run numbers of `runs.csv` and the report, each one number per run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Slowest follower's settling time in its final formation phase, s; null when some
    /// follower's final phase never settled.
    pub settling_time_s: Option<f64>,
    /// Times an error left its bound, summed over followers.
    pub bound_exits: u64,
    /// Samples in formation with an error outside its bound, summed over followers.
    pub samples_outside_bound: u64,
    /// Largest |z₁| over the final window, any follower and channel, m or rad.
    pub max_final_error: Option<f64>,
    /// Triggers per active sample, averaged over followers and channels.
    pub trigger_ratio: Option<f64>,
    /// Largest fraction of active samples a channel spent saturated, any follower.
    pub saturated_fraction: Option<f64>,
    /// Largest observer RMS velocity error (x̂₂ − η̇), any follower and channel.
    pub observer_rms_velocity: Option<f64>,
    /// Largest observer RMS disturbance error (D̂l − Dl), any follower and channel.
    pub observer_rms_disturbance: Option<f64>,
}

/// The metrics' names, in `runs.csv` order.
pub const METRICS: [&str; 8] = [
    "settling_time_s",
    "bound_exits",
    "samples_outside_bound",
    "max_final_error",
    "trigger_ratio",
    "saturated_fraction",
    "observer_rms_velocity",
    "observer_rms_disturbance",
];

fn max_of(xs: impl Iterator<Item = f64>) -> Option<f64> {
    xs.fold(None, |m, x| Some(m.map_or(x, |m: f64| m.max(x))))
}

impl Metrics {
    /// The metrics of a run's summary.
    pub fn from_summary(s: &Summary) -> Metrics {
        let f = &s.followers;
        let settling_time_s = if f.is_empty() || f.iter().any(|f| f.settling_time_s.is_none()) {
            None
        } else {
            max_of(f.iter().filter_map(|f| f.settling_time_s))
        };
        let ratios: Vec<f64> = f.iter().flat_map(|f| f.trigger_ratio).collect();
        Metrics {
            settling_time_s,
            bound_exits: f.iter().map(|f| f.bound_exits).sum(),
            samples_outside_bound: f.iter().map(|f| f.samples_outside_bound).sum(),
            max_final_error: max_of(f.iter().filter_map(|f| f.max_abs_error_last_10s).flatten()),
            trigger_ratio: (!ratios.is_empty())
                .then(|| ratios.iter().sum::<f64>() / ratios.len() as f64),
            saturated_fraction: max_of(f.iter().flat_map(|f| f.saturated_fraction)),
            observer_rms_velocity: max_of(f.iter().flat_map(|f| f.observer_rms_error.velocity)),
            observer_rms_disturbance: max_of(
                f.iter().flat_map(|f| f.observer_rms_error.disturbance),
            ),
        }
    }

    /// The metric called `name` ([`METRICS`]) as a number, if the run has it.
    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "settling_time_s" => self.settling_time_s,
            "bound_exits" => Some(self.bound_exits as f64),
            "samples_outside_bound" => Some(self.samples_outside_bound as f64),
            "max_final_error" => self.max_final_error,
            "trigger_ratio" => self.trigger_ratio,
            "saturated_fraction" => self.saturated_fraction,
            "observer_rms_velocity" => self.observer_rms_velocity,
            "observer_rms_disturbance" => self.observer_rms_disturbance,
            _ => None,
        }
    }
}

/// A finished run, as `runs/NNNNNNNN.json` keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Run index.
    pub index: u64,
    /// Point index (the parameter values).
    pub point: u64,
    /// Seed.
    pub seed: u64,
    /// Controller label.
    pub controller: String,
    /// The swept parameters' values, in the spec's order.
    pub values: Vec<Value>,
    /// `held`, `violated`, `unsettled` or `failed` (the summary's verdict).
    pub outcome: String,
    /// Why, for every outcome but `held`.
    pub reason: Option<String>,
    /// The numbers a sweep compares.
    pub metrics: Metrics,
    /// Wall time of the run, s (not in `runs.csv`, which stays the same on any machine).
    pub wall_time_s: f64,
    /// The engine's whole summary (null when the run could not start).
    pub summary: Option<Summary>,
}

/// Why a run ended as it did, in a few words.
pub fn reason(s: &Summary) -> Option<String> {
    match &s.outcome {
        Outcome::Held => None,
        Outcome::Failed { reason } => Some(reason.clone()),
        Outcome::Violated => {
            let who: Vec<String> = s
                .followers
                .iter()
                .filter(|f| f.outcome == Outcome::Violated)
                .map(|f| format!("{} ({} exits)", f.id, f.bound_exits))
                .collect();
            Some(format!(
                "left the bound: follower {}",
                who.join(", follower ")
            ))
        }
        Outcome::Unsettled => {
            let who: Vec<String> = s
                .followers
                .iter()
                .filter(|f| f.outcome == Outcome::Unsettled)
                .map(|f| {
                    let why = f.unsettled_reason.map_or("unsettled", |r| r.as_str());
                    format!("{} ({why})", f.id)
                })
                .collect();
            Some(format!("not settled: follower {}", who.join(", follower ")))
        }
    }
}

impl RunRecord {
    /// The record of a run that finished (or failed inside the engine) with `summary`.
    pub fn finished(run: &Run, summary: Summary, wall_time_s: f64) -> RunRecord {
        RunRecord {
            outcome: summary.outcome.verdict().to_owned(),
            reason: reason(&summary),
            metrics: Metrics::from_summary(&summary),
            summary: Some(summary),
            ..RunRecord::of(run, wall_time_s)
        }
    }

    /// The record of a run that could not start or stopped outside the engine's checks.
    pub fn failed(run: &Run, reason: String, wall_time_s: f64) -> RunRecord {
        RunRecord {
            outcome: "failed".into(),
            reason: Some(reason),
            ..RunRecord::of(run, wall_time_s)
        }
    }

    /// The run's identity (index, point, seed, controller, swept values) with no outcome yet.
    fn of(run: &Run, wall_time_s: f64) -> RunRecord {
        RunRecord {
            index: run.index,
            point: run.point,
            seed: run.seed,
            controller: run.controller.clone(),
            values: run.values.clone(),
            outcome: String::new(),
            reason: None,
            metrics: Metrics::default(),
            wall_time_s,
            summary: None,
        }
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
fn field(out: &mut String, text: &str) {
    if text.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&text.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(text);
    }
}

fn number(out: &mut String, digits: &mut ryu::Buffer, x: Option<f64>) {
    if let Some(x) = x.filter(|x| x.is_finite()) {
        out.push_str(digits.format_finite(x));
    }
}

/// `runs.csv`: a header and one row per record, in the order given. Numbers are in their
/// shortest round-trip form, so the file is the same for the same runs on any machine.
pub fn runs_csv(pointers: &[&str], records: &[RunRecord]) -> String {
    let mut out = String::from("run,point,seed,controller");
    for p in pointers {
        out.push(',');
        field(&mut out, p);
    }
    out.push_str(",outcome,reason");
    for m in METRICS {
        out.push(',');
        out.push_str(m);
    }
    out.push('\n');
    let mut digits = ryu::Buffer::new();
    for r in records {
        let _ = write!(out, "{},{},{},", r.index, r.point, r.seed);
        field(&mut out, &r.controller);
        for v in &r.values {
            out.push(',');
            match v {
                Value::String(s) => field(&mut out, s),
                other => field(&mut out, &other.to_string()),
            }
        }
        out.push(',');
        out.push_str(&r.outcome);
        out.push(',');
        field(&mut out, r.reason.as_deref().unwrap_or(""));
        for m in METRICS {
            out.push(',');
            match m {
                "bound_exits" => {
                    let _ = write!(out, "{}", r.metrics.bound_exits);
                }
                "samples_outside_bound" => {
                    let _ = write!(out, "{}", r.metrics.samples_outside_bound);
                }
                _ => number(&mut out, &mut digits, r.metrics.get(m)),
            }
        }
        out.push('\n');
    }
    out
}
