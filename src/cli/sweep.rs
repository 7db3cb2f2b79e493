//! `auvswarm sweep plan|run`: a sweep spec expanded, validated and run on this machine.

use std::path::Path;

use anyhow::Context;

use crate::sweep::runner::{self, Progress, RunOptions};
use crate::sweep::shard::{self, Shard};
use crate::sweep::{Plan, SweepSpec};

/// Reads and expands a spec file; the error says which field or run is at fault.
pub fn load_plan(path: &Path) -> anyhow::Result<Plan> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let spec =
        SweepSpec::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let plan = Plan::new(spec).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    plan.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(plan)
}

/// The plan's count line and one line per run: index, seed, controller, swept values.
pub fn plan_listing(plan: &Plan) -> anyhow::Result<String> {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} runs: {} points × {} seeds × {} controllers ({}); spec sha256 {}",
        plan.runs(),
        plan.points(),
        plan.spec().seeds.len(),
        plan.controller_labels().len(),
        plan.controller_labels().join(", "),
        plan.hash()
    );
    let mut header = vec!["run".to_owned(), "seed".into(), "controller".into()];
    header.extend(plan.pointers().iter().map(|p| p.to_string()));
    let _ = writeln!(out, "{}", header.join("\t"));
    for i in 0..plan.runs() {
        let run = plan.run(i).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut cells = vec![run.index.to_string(), run.seed.to_string(), run.controller];
        cells.extend(run.values.iter().map(|v| v.to_string()));
        let _ = writeln!(out, "{}", cells.join("\t"));
    }
    Ok(out)
}

/// `auvswarm sweep plan SPEC`: prints the runs; exit 2 on a bad spec.
pub fn plan_command(path: &Path) -> i32 {
    match load_plan(path).and_then(|p| plan_listing(&p)) {
        Ok(listing) => {
            // A reader that stops early (`| head`) is not an error of the plan.
            use std::io::Write as _;
            match std::io::stdout().lock().write_all(listing.as_bytes()) {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                    eprintln!("sweep plan: writing the plan: {e}");
                    1
                }
                _ => 0,
            }
        }
        Err(e) => {
            eprintln!("sweep plan: {e:#}");
            super::EXIT_BAD_INPUT
        }
    }
}

/// Threads to use when `--jobs` is not given: every core.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `auvswarm sweep run SPEC --out DIR [--shard K/N]`: runs (or resumes) the sweep, or one
/// shard of it (`--shard`, else a Slurm array's or an Indexed Job's variables), and writes
/// its outputs (a shard only its records: `sweep merge` writes the outputs). Exit 2 on a bad
/// spec, shard or a directory of another spec, 1 on an I/O error.
pub fn run_command(
    spec: &Path,
    out: &Path,
    jobs: Option<usize>,
    quiet: bool,
    shard: Option<&str>,
) -> i32 {
    let shard = match shard {
        Some(text) => Shard::parse(text).map(Some),
        None => Shard::from_env(|name| std::env::var(name).ok()),
    };
    let shard = match shard {
        Ok(s) => s.filter(|s| s.count > 1),
        Err(e) => {
            eprintln!("sweep run: {e}");
            return super::EXIT_BAD_INPUT;
        }
    };
    let plan = match load_plan(spec) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("sweep run: {e:#}");
            return super::EXIT_BAD_INPUT;
        }
    };
    if let Err(e) = runner::claim_dir(out, &plan) {
        eprintln!("sweep run: {e:#}");
        return super::EXIT_BAD_INPUT;
    }
    let opts = RunOptions {
        jobs: jobs.unwrap_or_else(default_jobs),
        progress: if quiet {
            Progress::Quiet
        } else {
            Progress::Auto
        },
        only: shard.map(|s| s.runs(plan.runs())),
        write_telemetry: true,
    };
    let started = std::time::Instant::now();
    let result = runner::run_sweep(&plan, out, &opts).and_then(|report| match shard {
        Some(_) => Ok(report),
        None => runner::write_outputs(out, &plan, &report.records).map(|_| report),
    });
    match result {
        Ok(report) => {
            let what = match shard {
                Some(s) => format!("shard {}/{} of {} runs: ", s.index, s.count, plan.runs()),
                None => String::new(),
            };
            println!(
                "{what}{} runs ({} run now, {} done before), {} failed, {:.1} s; results in {}",
                report.records.len(),
                report.ran,
                report.skipped,
                report.failed,
                started.elapsed().as_secs_f64(),
                out.display()
            );
            if shard.is_some() {
                println!("merge the shards' directories with: auvswarm sweep merge OUT DIR...");
            }
            0
        }
        Err(e) => {
            eprintln!("sweep run: {e:#}");
            1
        }
    }
}

/// `auvswarm sweep merge OUT DIR...`: the shards' records into the outputs of one run; exit 1
/// (with the missing run indices) when the shards do not make the whole sweep.
pub fn merge_command(out: &Path, dirs: &[std::path::PathBuf]) -> i32 {
    match shard::merge(out, dirs) {
        Ok((plan, runs)) => {
            println!(
                "merged {runs} runs of spec sha256 {} from {} directories into {}",
                plan.hash(),
                dirs.len(),
                out.display()
            );
            0
        }
        Err(e) => {
            eprintln!("sweep merge: {e}");
            1
        }
    }
}
