//! Sweeps: many runs of one base scenario over seeds, controllers and swept parameters.
//!
//! `spec` is the JSON a user writes; `sample` makes the points from the spec's master seed;
//! `plan` expands the spec into runs (run i a pure function of the spec and i) and builds
//! each run's scenario through the core's validation; `record` is a finished run and
//! `runs.csv`, `parquet` the same table as `runs.parquet`; `runner` the local thread pool with its atomic, resumable directory;
//! `stats` and `report` the per-group statistics and paired comparisons; `shard` one
//! machine's share of a sweep and the merge of the shards; `figures` the SVG figures drawn
//! from the records and the report. Synchronous like the core; the command line calls it and
//! it never calls the command line.

pub mod figures;
pub mod parquet;
pub mod plan;
pub mod record;
pub mod report;
pub mod runner;
pub mod sample;
pub mod shard;
pub mod spec;
pub mod stats;

pub use plan::{Plan, Run, RunError};
pub use spec::SweepSpec;
