//! The sweeps' tests in one binary: spec expansion and validation, the local runner and its
//! outputs (runs.parquet and the figures among them), the statistics of the report, and the
//! command line.

mod figures;
mod parquet;
mod plan;
mod report;
mod run;
mod shard;
