//! The sweeps' tests in one binary: spec expansion and validation, the local runner and its
//! outputs and figures, the statistics of the report, and the command line.

mod figures;
mod plan;
mod report;
mod run;
mod shard;
