//! The sweep spec as a user writes it (`api/sweeps/README.md`): decoding with errors that
//! name the field, the checks that need no scenario, and the spec's hash.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};

use crate::core::de::from_value;
use crate::core::scenario::Scenario;

/// Largest number of runs one spec may expand to.
pub const MAX_RUNS: u64 = 10_000_000;
/// Largest number of runs whose telemetry a spec may keep.
pub const MAX_KEPT_RUNS: usize = 100;

/// A sweep: a base scenario, the controllers and seeds every point runs with, and the
/// parameters that make the points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Free-form name, echoed in the report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The scenario every run starts from.
    pub base: Base,
    /// Controllers each point and seed runs with (a name such as `"ftitsmc"` for its
    /// defaults, or a controller object); empty = the base scenario's own.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub controllers: Vec<Value>,
    /// The seeds of the random streams each point runs with.
    pub seeds: Seeds,
    /// The swept parameters.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameters: Vec<Parameter>,
    /// How the parameters' values make the points.
    #[serde(default)]
    pub combine: Combine,
    /// Number of points for `lhs`, `sobol` and `random`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<u64>,
    /// Master seed of the parameter sampling and of the report's bootstrap.
    #[serde(default)]
    pub seed: u64,
    /// What a run keeps beyond its summary row (`"telemetry"`), for the runs in `keep_runs`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keep: Vec<Keep>,
    /// Run indices whose outputs named in `keep` are written.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keep_runs: Vec<u64>,
}

/// The base scenario: a preset with its parameters, or a scenario given inline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    /// A preset's name (`paper`, `paper-literal`, `swarm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// A whole scenario instead of a preset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<Box<Scenario>>,
    /// The swarm preset's follower count.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub followers: Option<u64>,
    /// The swarm preset's layout.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<String>,
    /// The swarm preset's slot spacing, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing: Option<f64>,
}

/// The seeds: `{"from": 1, "count": 100}` or a list.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Seeds {
    /// `count` consecutive seeds from `from`.
    Range {
        /// First seed.
        from: u64,
        /// How many.
        count: u64,
    },
    /// These seeds, in this order.
    List(Vec<u64>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SeedRange {
    from: u64,
    count: u64,
}

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let value = Value::deserialize(d)?;
        match value {
            Value::Array(_) => from_value::<Vec<u64>>(value)
                .map(Seeds::List)
                .map_err(|e| D::Error::custom(format!("a list of non-negative integers: {e}"))),
            Value::Object(_) => from_value::<SeedRange>(value)
                .map(|r| Seeds::Range {
                    from: r.from,
                    count: r.count,
                })
                .map_err(D::Error::custom),
            _ => Err(D::Error::custom(
                r#"expected {"from": first, "count": n} or a list of seeds"#,
            )),
        }
    }
}

impl Seeds {
    /// Number of seeds.
    pub fn len(&self) -> u64 {
        match self {
            Seeds::Range { count, .. } => *count,
            Seeds::List(v) => v.len() as u64,
        }
    }
    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The `k`-th seed (`k < len()`).
    pub fn get(&self, k: u64) -> u64 {
        match self {
            Seeds::Range { from, .. } => from.wrapping_add(k),
            Seeds::List(v) => v[k as usize],
        }
    }
}

/// One swept parameter: where it goes and the one way its values are given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// JSON pointer (RFC 6901) into the scenario, e.g. `/current/mu`.
    pub pointer: String,
    /// These values (any JSON), in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<Value>>,
    /// `count` numbers from `from` to `to`, evenly spaced on a linear or log scale.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<Range>,
    /// Drawn uniformly between `from` and `to`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uniform: Option<Bounds>,
    /// Drawn from a normal distribution.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<NormalParams>,
    /// Drawn so that its logarithm is uniform between those of `from` and `to` (both > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_uniform: Option<Bounds>,
}

/// An evenly spaced list of numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values (>= 1; 1 gives `from`).
    pub count: u64,
    /// Spacing: `linear` (default) or `log` (both ends > 0).
    #[serde(default)]
    pub scale: Scale,
}

/// The spacing of a [`Range`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Equal differences.
    #[default]
    Linear,
    /// Equal ratios.
    Log,
}

/// The ends of an interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// Lower end.
    pub from: f64,
    /// Upper end.
    pub to: f64,
}

/// A normal distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalParams {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (>= 0).
    pub sd: f64,
}

/// How the parameters' values make the points of the sweep.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Combine {
    /// Every combination of the listed values (first parameter slowest).
    #[default]
    Grid,
    /// The k-th value of every parameter together (equal list lengths).
    Zip,
    /// Latin hypercube of `samples` points.
    Lhs,
    /// `samples` points of an Owen-scrambled Sobol sequence.
    Sobol,
    /// `samples` independent draws.
    Random,
}

impl Combine {
    /// The name as the spec spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Combine::Grid => "grid",
            Combine::Zip => "zip",
            Combine::Lhs => "lhs",
            Combine::Sobol => "sobol",
            Combine::Random => "random",
        }
    }
    /// True for the ways that draw `samples` points.
    pub fn samples_points(self) -> bool {
        matches!(self, Combine::Lhs | Combine::Sobol | Combine::Random)
    }
}

/// Outputs a run may keep beyond its row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Keep {
    /// The run's telemetry.csv (one row per sample and follower).
    Telemetry,
}

impl SweepSpec {
    /// Decodes a spec from JSON text; the error names the field (`parameters[0].range.count: ...`).
    pub fn from_json(text: &str) -> Result<SweepSpec, String> {
        let value: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
        from_value(value)
    }

    /// The spec in its canonical form: compact JSON of the decoded spec, so whitespace,
    /// key order and defaults left out do not change it.
    pub fn canonical_json(&self) -> String {
        serde_json::to_string(self).expect("a spec serialises")
    }

    /// SHA-256 of the canonical form, hex: what a sweep directory and its shards are tied to.
    pub fn hash(&self) -> String {
        let digest = Sha256::digest(self.canonical_json().as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }
}
