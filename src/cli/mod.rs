//! The headless command line: one function per subcommand, called by `main`.

pub mod figures;
pub mod graph;
pub mod plots;
pub mod run;
pub mod sweep;

use crate::core::error::SimError;
use crate::core::scenario::{PRESET_PARAMETERS, PresetParams};

/// Exit status for bad input (the message goes to stderr on one line).
pub const EXIT_BAD_INPUT: i32 = 2;

/// The swarm preset's flags of `auvswarm run` and `auvswarm scenario`; the core checks
/// their values and which preset takes them.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct PresetArgs {
    /// Number of followers (swarm preset: 1 to 1000, default 10).
    #[arg(long)]
    pub followers: Option<u64>,
    /// How the slots are arranged (swarm preset): grid, line, wedge or ring (default grid).
    #[arg(long)]
    pub layout: Option<String>,
    /// Distance between neighbouring slots, m (swarm preset: 0.01 to 10000, default 4).
    #[arg(long)]
    pub spacing: Option<f64>,
}

impl PresetArgs {
    /// The core's parameters from these flags and a `--seed`.
    pub fn params(&self, seed: Option<u64>) -> PresetParams {
        PresetParams {
            followers: self.followers,
            layout: self.layout.clone(),
            spacing: self.spacing,
            seed,
        }
    }
}

/// A preset parameter's error worded for the command line: the parameter as its flag.
pub fn flag_error(e: SimError) -> anyhow::Error {
    match e {
        SimError::Invalid { field, message } if PRESET_PARAMETERS.contains(&field.as_str()) => {
            anyhow::anyhow!("--{field}: {message}")
        }
        other => anyhow::anyhow!("{other}"),
    }
}
