//! Shards: one machine's share of a sweep (runs with index ≡ K mod N), given as `--shard K/N`
//! or read from a Slurm job array or a Kubernetes Indexed Job; and the merge of the shards'
//! directories into the outputs of one unsharded run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::plan::Plan;
use super::record::RunRecord;
use super::runner::{self, SweepManifest};

/// Share `index` of `count` (0 ≤ index < count): the runs with run index ≡ index (mod count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

/// The variable a Kubernetes Indexed Job's pods are told the Job's `completions` in (the
/// Job sets `JOB_COMPLETION_INDEX` itself, but not the count).
pub const SHARDS_ENV: &str = "AUVSWARM_SHARDS";

impl Shard {
    /// `K/N` as `--shard` takes it.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard: expected K/N with 0 <= K < N (e.g. 0/4), got {text:?}");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index: u64 = k.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        Shard::new(index, count).ok_or_else(bad)
    }

    /// A shard, if `index < count`.
    pub fn new(index: u64, count: u64) -> Option<Shard> {
        (index < count).then_some(Shard { index, count })
    }

    /// The shard a batch system gives through the environment (`get` reads a variable):
    /// a Slurm job array (`SLURM_ARRAY_TASK_ID` less `SLURM_ARRAY_TASK_MIN`, of
    /// `SLURM_ARRAY_TASK_COUNT`), or a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX` of
    /// [`SHARDS_ENV`]); `None` when neither is there.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, String> {
        let number = |name: &str| -> Result<Option<u64>, String> {
            match get(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("{name}: expected a non-negative integer, got {v:?}")),
            }
        };
        if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
            let count = number("SLURM_ARRAY_TASK_COUNT")?.ok_or(
                "SLURM_ARRAY_TASK_ID is set but not SLURM_ARRAY_TASK_COUNT; give --shard K/N",
            )?;
            let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| {
                format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")
            })?;
            return Shard::new(index, count).map(Some).ok_or_else(|| {
                format!(
                    "task {id} of an array from {min} with {count} tasks is not shard K of {count} (an array with a step?); give --shard K/N"
                )
            });
        }
        if let Some(index) = number("JOB_COMPLETION_INDEX")? {
            let count = number(SHARDS_ENV)?.ok_or_else(|| {
                format!(
                    "JOB_COMPLETION_INDEX is set but not {SHARDS_ENV} (set it to the Job's completions); or give --shard K/N"
                )
            })?;
            return Shard::new(index, count).map(Some).ok_or_else(|| {
                format!("JOB_COMPLETION_INDEX {index} is not below {SHARDS_ENV} {count}")
            });
        }
        Ok(None)
    }

    /// This shard's run indices of a sweep of `runs` runs.
    pub fn runs(&self, runs: u64) -> Vec<u64> {
        (self.index..runs).step_by(self.count as usize).collect()
    }
}

/// Why a merge was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum MergeError {
    /// A directory could not be read or is not a sweep's.
    Unreadable(String),
    /// The directories hold sweeps of different specs.
    DifferentSpecs(String),
    /// Runs missing from every directory (the indices to run again).
    Missing(Vec<u64>),
    /// Runs found in more than one directory.
    Duplicated(Vec<u64>),
}

/// `3, 7-9, 12`: indices as ranges, for a message a user resubmits from.
pub fn index_ranges(indices: &[u64]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < indices.len() {
        let start = indices[k];
        let mut end = start;
        while k + 1 < indices.len() && indices[k + 1] == end + 1 {
            k += 1;
            end = indices[k];
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        k += 1;
    }
    parts.join(", ")
}

impl std::fmt::Display for MergeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MergeError::Unreadable(m) | MergeError::DifferentSpecs(m) => f.write_str(m),
            MergeError::Missing(v) => write!(f, "{} runs missing: {}", v.len(), index_ranges(v)),
            MergeError::Duplicated(v) => write!(
                f,
                "{} runs are in more than one directory: {}",
                v.len(),
                index_ranges(v)
            ),
        }
    }
}

fn manifest(dir: &Path) -> Result<SweepManifest, MergeError> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| MergeError::Unreadable(format!("{}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| {
        MergeError::Unreadable(format!("{}: not a sweep manifest ({e})", path.display()))
    })
}

/// Every record in `dir/runs`, by run index.
fn records(dir: &Path, runs: u64) -> Result<BTreeMap<u64, RunRecord>, MergeError> {
    let runs_dir = dir.join("runs");
    let entries = std::fs::read_dir(&runs_dir)
        .map_err(|e| MergeError::Unreadable(format!("{}: {e}", runs_dir.display())))?;
    let mut out = BTreeMap::new();
    for entry in entries {
        let entry =
            entry.map_err(|e| MergeError::Unreadable(format!("{}: {e}", runs_dir.display())))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(index) = name
            .strip_suffix(".json")
            .filter(|stem| stem.len() == 8 && stem.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|stem| stem.parse::<u64>().ok())
        else {
            continue;
        };
        if index >= runs {
            continue;
        }
        // An unreadable record is a run cut off: missing, to be run again.
        if let Some(r) = runner::read_record(dir, index) {
            out.insert(index, r);
        }
    }
    Ok(out)
}

/// Merges the shards' directories into `out`: checks they come from one spec and hold
/// every run exactly once, then writes the records and the outputs of an unsharded run
/// (the same `runs.csv`, byte for byte). Returns the plan and the number of runs.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> Result<(Plan, u64), MergeError> {
    let Some(first) = dirs.first() else {
        return Err(MergeError::Unreadable(
            "give at least one shard directory".into(),
        ));
    };
    let reference = manifest(first)?;
    let mut seen_dirs = Vec::new();
    let mut found: BTreeMap<u64, RunRecord> = BTreeMap::new();
    let mut duplicated = Vec::new();
    for dir in dirs {
        let m = manifest(dir)?;
        if m.spec_sha256 != reference.spec_sha256 {
            return Err(MergeError::DifferentSpecs(format!(
                "{} holds a sweep of spec sha256 {}, {} of {}: shards of different specs do not merge",
                dir.display(),
                m.spec_sha256,
                first.display(),
                reference.spec_sha256
            )));
        }
        // The same directory named twice (or through another path) counts once.
        let canonical = dir.canonicalize().unwrap_or_else(|_| dir.clone());
        if seen_dirs.contains(&canonical) {
            continue;
        }
        seen_dirs.push(canonical);
        for (index, r) in records(dir, m.runs)? {
            if found.insert(index, r).is_some() {
                duplicated.push(index);
            }
        }
    }
    if !duplicated.is_empty() {
        duplicated.sort_unstable();
        duplicated.dedup();
        return Err(MergeError::Duplicated(duplicated));
    }
    let plan = Plan::new(reference.spec.clone()).map_err(|e| {
        MergeError::Unreadable(format!("{}: {e}", first.join("sweep.json").display()))
    })?;
    if plan.hash() != reference.spec_sha256 {
        return Err(MergeError::Unreadable(format!(
            "{}: the spec's hash is {}, not the {} written beside it",
            first.join("sweep.json").display(),
            plan.hash(),
            reference.spec_sha256
        )));
    }
    let missing: Vec<u64> = (0..plan.runs())
        .filter(|i| !found.contains_key(i))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing(missing));
    }
    let io = |e: anyhow::Error| MergeError::Unreadable(format!("{}: {e:#}", out.display()));
    runner::claim_dir(out, &plan).map_err(io)?;
    let records: Vec<RunRecord> = found.into_values().collect();
    for r in &records {
        let path = runner::record_path(out, r.index);
        let text = serde_json::to_string(r).expect("records serialise");
        runner::write_atomic(&path, text.as_bytes())
            .map_err(|e| MergeError::Unreadable(format!("writing {}: {e}", path.display())))?;
    }
    runner::write_outputs(out, &plan, &records).map_err(io)?;
    Ok((plan, records.len() as u64))
}
