//! The `auvswarm` binary: a thin clap front over the library.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "auvswarm",
    version,
    about = "AUV swarm formation-control simulator"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Minimum spanning tree (Prim) of a JSON request: {"cost": [[...]]} or {"positions": [[x,y,z],...]}.
    Prim {
        /// Request file; stdin when omitted.
        input: Option<PathBuf>,
    },
    /// Minimum-cost assignment (Hungarian) of a JSON request: {"cost": [[...]], "maximize": false}.
    Hungarian {
        /// Request file; stdin when omitted.
        input: Option<PathBuf>,
    },
    /// Run a scenario headless (a preset name such as `paper`, or a JSON file) and write its outputs.
    Run {
        /// Preset name or scenario file.
        scenario: String,
        /// Output directory for telemetry.csv, events.json, summary.json and the figures.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Use this controller with its default gains instead of the scenario's (ppfntsmc, ftitsmc).
        #[arg(long)]
        controller: Option<String>,
        /// Seed of the random streams (overrides the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Also run the comparison controller and overlay the errors (paper Fig. 17).
        #[arg(long)]
        compare: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Print a built-in scenario as JSON (without a name: list the presets).
    Scenario {
        /// Preset name.
        name: Option<String>,
    },
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Prim { input } => auvswarm::cli::graph::prim_command(input.as_deref()),
        Command::Hungarian { input } => auvswarm::cli::graph::hungarian_command(input.as_deref()),
        Command::Run {
            scenario,
            out,
            controller,
            seed,
            compare,
            quiet,
        } => {
            let opts = auvswarm::cli::run::RunOptions {
                scenario,
                out,
                controller,
                seed,
                compare,
                quiet,
            };
            match auvswarm::cli::run::run_command(&opts) {
                Ok(code) => code,
                Err(e) => {
                    eprintln!("run: {e:#}");
                    auvswarm::cli::EXIT_BAD_INPUT
                }
            }
        }
        Command::Scenario { name } => auvswarm::cli::run::scenario_command(name.as_deref()),
    };
    std::process::exit(code);
}
