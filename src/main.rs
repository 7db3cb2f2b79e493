//! The `auvswarm` binary: a thin clap front over the library.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "auvswarm", version, about = "AUV swarm formation-control simulator")]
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
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Prim { input } => auvswarm::cli::graph::prim_command(input.as_deref()),
        Command::Hungarian { input } => auvswarm::cli::graph::hungarian_command(input.as_deref()),
    };
    std::process::exit(code);
}
