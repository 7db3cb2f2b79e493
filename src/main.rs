//! The `auvswarm` binary: a thin clap front over the library.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "auvswarm",
    version,
    about = "AUV swarm formation-control simulator",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Server options, for `auvswarm` without a subcommand (the same as `auvswarm serve`).
    #[command(flatten)]
    serve: auvswarm::config::Config,
}

#[derive(Subcommand)]
enum Command {
    /// Run the HTTP/WebSocket session server (the default when no subcommand is given).
    Serve(auvswarm::config::Config),
    /// Exit 0 when the server at --addr answers GET /healthz with 200 (container HEALTHCHECK).
    Healthcheck {
        /// Server address; an unspecified IP (0.0.0.0) is probed on loopback.
        #[arg(long, env = "AUVSWARM_ADDR", default_value = auvswarm::config::DEFAULT_ADDR)]
        addr: SocketAddr,
    },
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
        /// The swarm preset's parameters.
        #[command(flatten)]
        preset: auvswarm::cli::PresetArgs,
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
        /// Also write the run as an MCAP recording (Foxglove) to this file.
        #[arg(long, value_name = "FILE")]
        mcap: Option<PathBuf>,
        /// Integrate with this scheme instead of the scenario's: coupled, multirate or
        /// multirate-rk3 (docs/integration.md).
        #[arg(long, value_name = "SCHEME")]
        integration: Option<String>,
    },
    /// Sweeps: many runs of one scenario over seeds, controllers and parameters (see docs/sweeps.md).
    Sweep {
        #[command(subcommand)]
        command: SweepCommand,
    },
    /// Print a built-in scenario as JSON (without a name: list the presets).
    Scenario {
        /// Preset name.
        name: Option<String>,
        /// The swarm preset's parameters.
        #[command(flatten)]
        preset: auvswarm::cli::PresetArgs,
        /// The scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Expand a sweep spec, validate every run's scenario and print the runs and their count.
    Plan {
        /// Sweep spec file (JSON; format in api/sweeps/README.md).
        spec: PathBuf,
    },
    /// Run a sweep on this machine (resuming one cut off in the same directory).
    Run {
        /// Sweep spec file (JSON).
        spec: PathBuf,
        /// Output directory: sweep.json, runs/, runs.csv, timings.csv, report.json, report.md, figures/.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads, at least 1 (default: every core).
        #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
        jobs: Option<usize>,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
        /// Run only shard K of N (runs with index ≡ K mod N); without it, a Slurm job
        /// array's or a Kubernetes Indexed Job's variables give the shard (docs/sweeps.md).
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
    },
    /// Merge the directories of a sharded sweep into the outputs of one unsharded run.
    Merge {
        /// Output directory.
        out: PathBuf,
        /// The shards' directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        None => serve(cli.serve),
        Some(Command::Serve(config)) => serve(config),
        Some(Command::Healthcheck { addr }) => {
            match auvswarm::server::healthcheck(addr, Duration::from_secs(3)) {
                Ok(()) => 0,
                Err(e) => {
                    eprintln!("healthcheck: {e}");
                    1
                }
            }
        }
        Some(Command::Prim { input }) => auvswarm::cli::graph::prim_command(input.as_deref()),
        Some(Command::Hungarian { input }) => {
            auvswarm::cli::graph::hungarian_command(input.as_deref())
        }
        Some(Command::Run {
            scenario,
            preset,
            out,
            controller,
            seed,
            compare,
            quiet,
            mcap,
            integration,
        }) => {
            let opts = auvswarm::cli::run::RunOptions {
                scenario,
                preset: preset.params(None),
                out,
                controller,
                seed,
                compare,
                quiet,
                mcap,
                integration,
            };
            match auvswarm::cli::run::run_command(&opts) {
                Ok(code) => code,
                Err(e) => {
                    eprintln!("run: {e:#}");
                    auvswarm::cli::EXIT_BAD_INPUT
                }
            }
        }
        Some(Command::Sweep { command }) => match command {
            SweepCommand::Plan { spec } => auvswarm::cli::sweep::plan_command(&spec),
            SweepCommand::Run {
                spec,
                out,
                jobs,
                quiet,
                shard,
            } => auvswarm::cli::sweep::run_command(&spec, &out, jobs, quiet, shard.as_deref()),
            SweepCommand::Merge { out, dirs } => auvswarm::cli::sweep::merge_command(&out, &dirs),
        },
        Some(Command::Scenario { name, preset, seed }) => {
            auvswarm::cli::run::scenario_command(name.as_deref(), &preset.params(seed))
        }
    };
    std::process::exit(code);
}

fn serve(config: auvswarm::config::Config) -> i32 {
    match auvswarm::server::serve(config) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("serve: {e:#}");
            1
        }
    }
}
