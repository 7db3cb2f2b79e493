//! The sweeps' tests in one binary: spec expansion and validation, the local runner and its
//! outputs (runs.parquet and the figures among them), the statistics of the report, the
//! command line, and the shipped batch files.

mod deploy;
mod figures;
mod parquet;
mod plan;
mod report;
mod run;
mod shard;
