//! The sweeps' tests in one binary: spec expansion and validation, the local runner and its
//! outputs, the statistics of the report, and the command line.

mod plan;
mod report;
mod run;
mod shard;
