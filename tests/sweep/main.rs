//! The sweeps' tests in one binary: spec expansion and validation, the local runner and its
//! outputs, the statistics of the report, the command line, and the shipped batch files.

mod deploy;
mod plan;
mod report;
mod run;
mod shard;
