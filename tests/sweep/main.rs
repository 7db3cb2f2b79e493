//! The sweeps' tests in one binary: spec expansion and validation, the local runner and its
//! outputs (runs.parquet among them), the statistics of the report, and the command line.

mod parquet;
mod plan;
mod report;
mod run;
mod shard;
