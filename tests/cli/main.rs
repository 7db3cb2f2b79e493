//! The command line's tests in one binary: `run`, the graph commands, figures and recordings.

mod cli_run;
mod graph_cli;
mod plots;
mod recording;
mod swarm_cli;
